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

"""
The session guard names each test that left a Fast DDS file in /dev/shm, and removes what is dead.

A pytest session of its own (``-p mems_gyro_testing.shm_guard``, as
pytest.ini loads it) runs four tests that stand for the four cases: one
leaves a file nobody owns (a killed participant's), one a file that this
session's process keeps mapped (Fast DDS's map of a dead peer's segment),
one a file that a process it started still holds at the session's end,
and one removes what it made; a file that only an unrelated live process
holds is not the session's. The files are real /dev/shm files named as Fast DDS
names its segments, unique to this test.
"""

import os
import subprocess
import sys
import textwrap
import time

from mems_gyro_testing import SHM_DIR, shm_owners, shm_snapshot
from mems_gyro_testing.shm import shared_port
from mems_gyro_testing.shm_guard import ShmGuard

SESSION = """
import mmap, os, subprocess, time
from pathlib import Path
SHM = Path({shm!r})
TAG = {tag!r}
KEEP = []

def _make(name):
    path = SHM / f'fastdds_{{TAG}}{{name}}'
    path.write_bytes(bytes(4096))
    return path

def test_leaves_a_dead_file():
    _make('dead')

def test_leaves_a_file_this_process_maps():
    path = _make('mapped')
    with open(path, 'r+b') as f:
        KEEP.append(mmap.mmap(f.fileno(), 4096))

def test_leaves_a_file_another_process_holds():
    path = _make('held')
    holder = subprocess.Popen(['sh', '-c', f'exec 3<{{path}}; echo $$ > {{path}}.pid; sleep 60'])
    while not Path(f'{{path}}.pid').exists():
        time.sleep(0.01)
    Path(f'{{path}}.pid').unlink()
    KEEP.append(holder)

def test_cleans_up_after_itself():
    _make('clean').unlink()
"""


def test_the_guard_names_each_leaving_test_and_removes_only_the_dead(tmp_path):
    tag = f'guardtest{os.getpid()}x'
    (tmp_path / 'pytest.ini').write_text('[pytest]\n')
    (tmp_path / 'test_leaving.py').write_text(
        textwrap.dedent(SESSION.format(shm=str(SHM_DIR), tag=tag)))
    before = shm_snapshot()
    try:
        res = subprocess.run(
            [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
             '-p', 'mems_gyro_testing.shm_guard', '-p', 'no:randomly', 'test_leaving.py'],
            cwd=tmp_path, capture_output=True, text=True, timeout=120)
        out = res.stdout
        assert res.returncode == 0, out + res.stderr
        assert 'Fast DDS files left in /dev/shm' in out, out
        assert '3 Fast DDS file(s) in /dev/shm outlived the test that made them' in out, out
        lines = {line.split(': ', 1)[0].strip(): line for line in out.splitlines()
                 if line.startswith('  test_leaving.py::')}
        dead = lines['test_leaving.py::test_leaves_a_dead_file']
        assert (f'fastdds_{tag}dead (owned after the test by nobody); '
                'removed at the session') in dead
        mapped = lines['test_leaving.py::test_leaves_a_file_this_process_maps']
        assert (f'fastdds_{tag}mapped (owned after the test by this pytest process); '
                'removed at the session') in mapped
        held = lines['test_leaving.py::test_leaves_a_file_another_process_holds']
        assert f'fastdds_{tag}held (owned after the test by pid ' in held
        assert "STILL OWNED at the session's end by pid " in held
        assert 'test_cleans_up_after_itself' not in out
        left = {n for n in shm_snapshot() - before if tag in n}
        assert left == {f'fastdds_{tag}held'}      # the one a live process holds
    finally:
        subprocess.run(['pkill', '-f', f'fastdds_{tag}held'], check=False)
        for name in shm_snapshot() - before:
            if tag in name:
                (SHM_DIR / name).unlink()


def test_a_session_that_leaves_nothing_says_nothing(tmp_path):
    (tmp_path / 'pytest.ini').write_text('[pytest]\n')
    (tmp_path / 'test_clean.py').write_text('def test_nothing():\n    assert True\n')
    res = subprocess.run(
        [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
         '-p', 'mems_gyro_testing.shm_guard', 'test_clean.py'],
        cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'Fast DDS files left' not in res.stdout


def test_another_runs_live_file_and_the_shared_ports_are_not_this_sessions():
    """On a shared machine a file appears that only an unrelated live process owns: not named."""
    tag = f'guardtest{os.getpid()}y'
    guard = ShmGuard()
    before = shm_snapshot()
    theirs, ours = SHM_DIR / f'fastdds_{tag}theirs', SHM_DIR / f'fastdds_{tag}ours'
    try:
        for path in (theirs, ours):
            path.write_bytes(bytes(4096))
        # the holder's parent, sh, exits at once: it is reparented, no process of this session's
        holder = f'(exec 3<{theirs}; exec sleep 60) >/dev/null 2>&1 & echo $!'
        pid = int(subprocess.run(['sh', '-c', holder], capture_output=True, text=True,
                                 timeout=30).stdout)
        for _ in range(500):
            if shm_owners([theirs.name])[theirs.name]:
                break
            time.sleep(0.01)
        assert shm_owners([theirs.name])[theirs.name] == [pid]
        guard.after_test('t::one', before)
        assert set(guard.left) == {ours.name}       # nobody owns it: this session's to report
        assert guard.left[ours.name] == ('t::one', [])
        assert shared_port('fastdds_port7001') and not shared_port('fastdds_port27911')
    finally:
        subprocess.run(['pkill', '-f', f'fastdds_{tag}theirs'], check=False)
        for path in (theirs, ours):
            path.unlink(missing_ok=True)
