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

"""A hung teardown names its Python and native stacks and ends; one in time leaves nothing."""

import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

from mems_gyro_nodes import runner
from mems_gyro_nodes.teardown_watch import running_members, TeardownWatch
import pytest

GDB = shutil.which('gdb')


def _ptrace_denied() -> bool:
    """Yama's ptrace_scope 1 and up forbid a child to attach to its parent."""
    scope = Path('/proc/sys/kernel/yama/ptrace_scope')
    return scope.exists() and scope.read_text().strip() != '0'


def _python(code: str) -> subprocess.CompletedProcess:
    # capture_output reads stderr to its end: a child left holding it would hold this run
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, cwd=os.getcwd())


@pytest.mark.skipif(GDB is None or _ptrace_denied(), reason='needs gdb allowed to attach')
def test_a_hung_teardown_prints_native_then_python_stacks_and_exits_1():
    code = ('import time\n'
            'from mems_gyro_nodes.teardown_watch import TeardownWatch\n'
            'TeardownWatch(4.0, native_lead_s=2.5).arm()\n'
            'def destroy_that_hangs():\n'
            '    time.sleep(100)   # a wait in native code, as rclpy destroy_when_not_in_use\n'
            'destroy_that_hangs()\n')
    res = _python(code)
    assert res.returncode == 1, res.stderr
    err = res.stderr
    native = err.index('[teardown] still running after 1.5 s: the native stacks of process')
    python = err.index('Timeout (0:00:04)!')
    assert native < python, err
    stacks = err[native:python]
    assert 'Thread 1' in stacks and '\n#0 ' in stacks, stacks
    assert 'sleep' in stacks, stacks        # the native frame the hang waits in
    assert 'destroy_that_hangs' in err[python:]


def test_a_teardown_in_time_leaves_no_child_and_prints_nothing():
    """A cancel returns with nothing of the child's session running, its ``sleep`` included."""
    code = ('import os, time\n'
            'from mems_gyro_nodes.teardown_watch import running_members, TeardownWatch\n'
            "w = TeardownWatch(3.0, native_lead_s=2.0, gdb='gdb')\n"
            'w.arm()\n'
            'child = w._child.pid\n'
            'while len(running_members(child)) < 2:   # the shell and its first sleep\n'
            '    time.sleep(0.01)\n'
            'w.cancel()\n'
            'print(running_members(child))\n'
            'time.sleep(4.0)   # past both limits: neither fires\n')
    res = _python(code)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == '[]'
    assert res.stderr == ''


def test_running_members_sees_a_group_and_not_its_zombies():
    sleeper = subprocess.Popen(['sleep', '30'], start_new_session=True)
    try:
        assert running_members(sleeper.pid) == [sleeper.pid]
        sleeper.kill()
        for _ in range(500):      # killed, not reaped: a zombie, which does not run
            if not running_members(sleeper.pid):
                break
            time.sleep(0.01)
        assert running_members(sleeper.pid) == []
        assert sleeper.poll() == -9    # it was a zombie until now: reaped only here
    finally:
        sleeper.kill()
        sleeper.wait()
    assert os.getpid() in running_members(os.getpgid(0))   # a running member is seen


def test_a_process_that_dies_in_its_teardown_frees_its_stderr_at_once():
    """The waiting child sees its process gone and ends before its delay, holding no pipe."""
    code = ('import os\n'
            'from mems_gyro_nodes.teardown_watch import TeardownWatch\n'
            "TeardownWatch(60.0, native_lead_s=57.0, gdb='gdb').arm()\n"
            'os._exit(3)   # killed while tearing down\n')
    res = _python(code)     # returns when the last holder of stderr closes it
    assert res.returncode == 3
    assert '[teardown]' not in res.stderr, res.stderr


def test_without_gdb_only_the_python_limit_is_armed(monkeypatch):
    calls = []
    monkeypatch.setattr('faulthandler.dump_traceback_later',
                        lambda timeout, exit: calls.append(('armed', timeout, exit)))
    monkeypatch.setattr('faulthandler.cancel_dump_traceback_later',
                        lambda: calls.append('cancelled'))
    w = TeardownWatch(runner.TEARDOWN_LIMIT_S, gdb='')
    w.arm()
    assert w._child is None
    w.cancel()
    assert calls == [('armed', runner.TEARDOWN_LIMIT_S, True), 'cancelled']
