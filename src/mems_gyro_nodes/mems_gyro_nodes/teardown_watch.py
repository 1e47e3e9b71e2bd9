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
A limit on a node process's teardown that says where a hang is, in Python and in native code.

RELIABILITY.md row 81: a node that finished its run hung in its teardown,
inside rclpy's native destruction of the node handle.  faulthandler's
timer (a C thread: it needs no GIL, which the hung call may hold) dumps
the Python stacks and exits 1, but a Python stack that ends in a native
call says nothing of the lock or wait inside rcl, rmw or Fast DDS.  So,
where gdb is installed, a child process started as the teardown begins
waits a little less than the limit and then prints every thread's native
stack of this process (``gdb -p``) to the same stderr.  A teardown that
ends in time kills that child, which by then has only slept.
"""

from __future__ import annotations

import contextlib
import faulthandler
import os
import shlex
import shutil
import signal
import subprocess
import time
from typing import List, Optional

#: how long before the limit the native stacks are taken [s]: gdb attaches, reads the
#: libraries' symbols and walks every thread (a few seconds), the process stopped meanwhile
NATIVE_LEAD_S = 10.0
#: how often the waiting child checks that its process is still there [s]
POLL_S = 0.5
#: how long cancel waits for the killed child's session to end [s]: SIGKILL is delivered,
#: not carried out, when kill returns, and a loaded core may run the dying ``sleep`` late
CANCEL_WAIT_S = 5.0
#: gdb's arguments that print every thread's native stack and nothing else of its own (no
#: init files, no banner, no auto-loaded scripts' warnings); the bench's cores use them too
GDB_ALL_STACKS = ('-batch', '-nx', '-q', '-iex', 'set auto-load off', '-ex', 'thread apply all bt')


def native_stack_command(pid: int, delay_s: float, gdb: str) -> str:
    """
    Give the shell command that waits ``delay_s`` and then prints ``pid``'s native stacks.

    It checks every ``POLL_S`` that ``pid`` still runs (not gone, not a
    zombie that its parent has yet to reap) and ends when it does not: a
    process killed in its teardown leaves no child holding its stderr (a
    parent that reads that pipe to its end before it reaps would wait).
    """
    polls = max(1, round(delay_s / POLL_S))
    alive = f"kill -0 {pid} 2>/dev/null && ! grep -qs '^State:[[:space:]]*Z' /proc/{pid}/status"
    return (f'n={polls}; while [ $n -gt 0 ]; do sleep {POLL_S:g}; {alive} || exit 0; '
            f'n=$((n - 1)); done; echo "[teardown] still running after '
            f'{delay_s:g} s: the native stacks of process {pid} (gdb) follow" >&2; '
            f'exec {shlex.join([gdb, "-p", str(pid), *GDB_ALL_STACKS])} >&2')


def running_members(pgid: int) -> List[int]:
    """
    Give the processes of group ``pgid`` that still run: not gone, not zombies.

    ``killpg(pgid, 0)`` cannot tell: it succeeds while an orphaned member
    is a zombie that its new parent has yet to reap, and a zombie holds no
    file and prints nothing.
    """
    members = []
    for entry in os.scandir('/proc'):
        if not entry.name.isdigit():
            continue
        try:
            with open(f'/proc/{entry.name}/stat', 'rb') as stat:
                fields = stat.read().rsplit(b')', 1)[1].split()
        except (OSError, IndexError):   # gone while read
            continue
        if int(fields[2]) == pgid and fields[0] not in (b'Z', b'X'):
            members.append(int(entry.name))
    return members


class TeardownWatch:
    """Arm while a process tears down; cancel once it is torn down."""

    def __init__(self, limit_s: float, native_lead_s: float = NATIVE_LEAD_S,
                 gdb: Optional[str] = None):
        self.limit_s = limit_s
        self.native_at_s = max(0.0, limit_s - native_lead_s)
        self.gdb = gdb if gdb is not None else shutil.which('gdb')
        self._child: Optional[subprocess.Popen] = None

    def arm(self) -> None:
        """Start the limit: Python stacks and exit 1 at ``limit_s``, native ones before."""
        faulthandler.dump_traceback_later(self.limit_s, exit=True)
        if not self.gdb:
            return
        try:   # its own session, so that cancel ends the shell and its sleep together
            self._child = subprocess.Popen(
                ['sh', '-c', native_stack_command(os.getpid(), self.native_at_s, self.gdb)],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, start_new_session=True)
        except OSError:   # no sh, no process left to start: the Python stacks still come
            self._child = None

    def cancel(self) -> None:
        """
        End the limit and the child that would take the native stacks.

        It returns once nothing of the child's session runs: the shell is
        reaped here, and its ``sleep`` of the moment, killed with it but
        reparented, is waited for until it is gone or a zombie.
        """
        faulthandler.cancel_dump_traceback_later()
        child, self._child = self._child, None
        if child is None:
            return
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(child.pid, signal.SIGKILL)
        deadline = time.monotonic() + CANCEL_WAIT_S
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.wait(timeout=CANCEL_WAIT_S)
        while running_members(child.pid) and time.monotonic() < deadline:
            time.sleep(0.005)
