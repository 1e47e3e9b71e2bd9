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
A pytest plugin: every Fast DDS file a test leaves in /dev/shm is named with its test, and removed.

Each test's sandbox removes the dead files its test made (``Sandbox.close``),
but only those no live process owns at that moment. A file still mapped
then (a killed node's segment that a dying survivor or this process still
maps) loses its last owner after the test, and stays: full suites left
one participant segment so (RELIABILITY.md row 85). So after
each test this plugin notes the Fast DDS files that appeared during it and
are still there, with the processes that own them (files that only
another run's live processes own are that run's, on a shared machine, and
the ports every domain shares are nobody's to report); at the session's end it
removes those nobody else owns and no live participant locks (this
process's maps of a dead peer's segment do not count: its tests are over)
and says, in the terminal summary, which test left what, and whether
anything is still owned (by this session's own process: a participant
never destroyed). ``pytest.ini`` loads it for every suite (``-p``).
"""

from __future__ import annotations

import os
from typing import Dict, List, Optional, Tuple

import pytest

from .shm import cleanup_shm, shared_port, shm_owners, shm_snapshot

#: files that end with these go with their segment or port and are not reported on their own
_COMPANIONS = ('_el', '_mutex')


class ShmGuard:
    """The files each test left, and the session's sweep of them."""

    def __init__(self) -> None:
        self.before_session = shm_snapshot()
        #: file -> (the test during which it appeared, its owners just after that test)
        self.left: Dict[str, Tuple[str, List[int]]] = {}
        self.removed: List[str] = []
        self.still_there: Dict[str, List[int]] = {}

    def after_test(self, nodeid: str, before: set[str]) -> None:
        new = {n for n in shm_snapshot() - before
               if not n.endswith(_COMPANIONS) and not shared_port(n)}
        for name, pids in shm_owners(new).items():
            if pids and not any(_descends_from_me(p) for p in pids):
                continue    # another run's on a shared machine, alive: not this session's
            self.left.setdefault(name, (nodeid, pids))

    def sweep(self) -> None:
        self.removed = cleanup_shm(self.before_session, ignore_pids=[os.getpid()])
        there = shm_snapshot()
        self.still_there = shm_owners({n for n in self.left if n in there})

    def lines(self) -> List[str]:
        """Say which test left which file, and what became of it."""
        if not self.left:
            return []
        out = [f'{len(self.left)} Fast DDS file(s) in /dev/shm outlived the test that made '
               'them (each test removes only the files no process owns as it ends):']
        for name in sorted(self.left, key=lambda n: (self.left[n][0], n)):
            nodeid, pids = self.left[name]
            fate = ("removed at the session's end" if name in self.removed
                    else "gone by the session's end" if name not in self.still_there
                    else "STILL OWNED at the session's end by "
                    + (_who(self.still_there[name]) or 'a flocked lock'))
            out.append(f'  {nodeid}: {name} (owned after the test by {_who(pids) or "nobody"}); '
                       f'{fate}')
        return out


def _descends_from_me(pid: int) -> bool:
    """Whether ``pid`` is this process or one it started (a node, through its wrapper too)."""
    me = os.getpid()
    while pid > 1:
        if pid == me:
            return True
        try:
            with open(f'/proc/{pid}/stat', 'rb') as stat:
                pid = int(stat.read().rsplit(b')', 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            return False
    return False


def _who(pids: List[int]) -> str:
    me = os.getpid()
    return ', '.join('this pytest process' if p == me else f'pid {p}' for p in pids)


_guard: Optional[ShmGuard] = None


def pytest_sessionstart(session) -> None:
    global _guard
    _guard = ShmGuard()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    before = shm_snapshot()
    yield
    if _guard is not None:
        _guard.after_test(item.nodeid, before)


def pytest_sessionfinish(session, exitstatus) -> None:
    if _guard is not None:
        _guard.sweep()


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    lines = _guard.lines() if _guard is not None else []
    if lines:
        terminalreporter.section('Fast DDS files left in /dev/shm')
        for line in lines:
            terminalreporter.write_line(line)
