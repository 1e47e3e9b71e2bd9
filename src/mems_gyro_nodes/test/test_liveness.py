# Copyright 2026 The mems_gyro Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The liveness lock: held while a process lives, free once it is killed, gone at a normal end."""

import os
import signal
import subprocess
import sys
import time

from mems_gyro_nodes import liveness
import pytest


HOLDER = """
import sys, time
from pathlib import Path
from mems_gyro_nodes.liveness import LivenessLock
lock = LivenessLock(Path(sys.argv[1]))
print('held' if lock.acquire(retry_s=0.2) else 'refused', flush=True)
time.sleep(60)
"""


@pytest.fixture
def lock_folder(tmp_path, monkeypatch):
    monkeypatch.setenv(liveness.DIR_ENV, str(tmp_path / 'alive'))
    return tmp_path / 'alive'


def _holder(path):
    p = subprocess.Popen([sys.executable, '-c', HOLDER, str(path)], stdout=subprocess.PIPE,
                         text=True, env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    return p, p.stdout.readline().strip()


def test_path_names_domain_namespace_and_node(lock_folder):
    assert liveness.lock_path(7, '/', 'plant') == lock_folder / '7' / '_' / 'plant.lock'
    assert liveness.lock_path(7, '/gyro/a', 'plant') == lock_folder / '7' / 'gyro.a' / 'plant.lock'


def test_killed_holder_frees_the_lock_at_once(lock_folder):
    path = liveness.lock_path(3, '/', 'force_balance')
    assert liveness.is_held(path) is None               # never started here: no evidence
    p, said = _holder(path)
    try:
        assert said == 'held'
        assert liveness.is_held(path) is True
        assert liveness.is_held(path) is True            # checking leaves it held
        again, second = _holder(path)                    # a second node of the same name
        again.kill()
        again.wait()
        assert second == 'refused'
        p.send_signal(signal.SIGKILL)
        p.wait()
        t0 = time.monotonic()
        assert liveness.is_held(path) is False           # the file stays, nobody holds it
        assert time.monotonic() - t0 < 1.0
    finally:
        p.kill()
        p.wait()
    # a new node of that name takes the stale file over
    lock = liveness.LivenessLock(path)
    assert lock.acquire()
    lock.release()


def test_normal_end_removes_the_file(lock_folder):
    lock = liveness.LivenessLock(liveness.lock_path(5, '/ns', 'scenario'))
    assert lock.acquire() and lock.held
    assert lock.path.read_text() == f'{os.getpid()}\n'
    lock.release()
    lock.release()                                       # idempotent
    assert not lock.path.exists() and not lock.held
    assert liveness.is_held(lock.path) is None
    assert (lock_folder.stat().st_mode & 0o1777) == 0o1777
