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
Fast DDS files in /dev/shm: which exist, which a live process owns, and removing the rest.

Fast DDS 3 keeps its shared-memory transport in /dev/shm: a segment per
participant (``fastdds_<guid>``), port queues (``fastdds_port<N>``, N from
the domain's port range, plus ``fastdds_port7000..`` shared by every domain)
and their semaphores (``sem.fastdds_port<N>_mutex``), each file with a
``<name>_el`` lock file that its owner keeps flocked while it lives (the
mark ``fastdds shm clean`` checks). A SIGKILLed participant leaves them
all behind; nothing else removes them.

A file counts as owned while any live process maps it or holds it open, or
while its ``_el`` lock is flocked; only files nobody owns are removed, the
lock held while removing.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path
import re
import time
from typing import Iterable, Optional

SHM_DIR = Path('/dev/shm')
_SHM_RX = re.compile(r'^(sem\.)?(fastdds|fastrtps)_')


def shared_port(name: str) -> bool:
    """Whether a port file is every domain's (below 7400: ``fastdds_port7000``...), not one's."""
    digits = name[len('fastdds_port'):]
    return name.startswith('fastdds_port') and digits.isdigit() and int(digits) < 7400


def shm_snapshot() -> set[str]:
    """Names of the Fast DDS files in /dev/shm now."""
    try:
        return {n for n in os.listdir(SHM_DIR) if _SHM_RX.match(n)}
    except FileNotFoundError:
        return set()


def _names_of_pid(pid: str, prefix: str = str(SHM_DIR) + '/') -> set[str]:
    names: set[str] = set()
    with contextlib.suppress(OSError):
        with open(f'/proc/{pid}/maps', errors='replace') as f:
            for line in f:
                i = line.find(prefix)
                if i >= 0:
                    names.add(line[i + len(prefix):].rstrip('\n').removesuffix(' (deleted)'))
    with contextlib.suppress(OSError):
        for fd in os.listdir(f'/proc/{pid}/fd'):
            try:
                target = os.readlink(f'/proc/{pid}/fd/{fd}')
            except OSError:
                continue
            if target.startswith(prefix):
                names.add(target[len(prefix):].removesuffix(' (deleted)'))
    return names


def shm_files_of(pid: int) -> set[str]:
    """/dev/shm names a live process maps or holds open."""
    return _names_of_pid(str(pid))


def _names_by_pid():
    """Yield each live process's pid and the /dev/shm names it maps or holds open."""
    for pid in os.listdir('/proc'):
        if pid.isdigit():
            yield int(pid), _names_of_pid(pid)


def shm_in_use(ignore_pids: Iterable[int] = ()) -> set[str]:
    """/dev/shm names mapped or held open by any live process (but ``ignore_pids``)."""
    ignored = set(ignore_pids)
    return set().union(*(names for pid, names in _names_by_pid() if pid not in ignored))


def shm_owners(names: Iterable[str]) -> dict[str, list[int]]:
    """Give the live processes that map or hold open each of ``names``."""
    found: dict[str, list[int]] = {n: [] for n in names}
    for pid, mapped in _names_by_pid():
        for n in mapped & found.keys():
            found[n].append(pid)
    return found


def _try_flock(path: Path) -> Optional[int]:
    """Fd holding an exclusive flock on ``path``; None if another process holds it."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def _age_s(name: str, now: float) -> float:
    try:
        st = os.stat(SHM_DIR / name)
    except OSError:
        return float('inf')
    return now - max(st.st_mtime, st.st_ctime)


def cleanup_shm(before: Optional[Iterable[str]] = None, min_age_s: float = 0.0,
                dry_run: bool = False, ignore_pids: Iterable[int] = ()) -> list[str]:
    """
    Remove the Fast DDS files no live process owns; returns their names.

    ``before``: a ``shm_snapshot()`` taken earlier; only files created since
    are considered (a test cleans what it made). None: every Fast DDS file
    in /dev/shm (what ``clean_shm`` does after a killed run). Files younger
    than ``min_age_s`` are kept: a participant being created has not locked or
    mapped its files yet. ``dry_run``: remove nothing, return what would go.
    ``ignore_pids``: processes whose maps and open files do not count as
    owning (a test session's own, once its tests are over: Fast DDS can keep
    a dead peer's segment mapped in a process that read from it, RELIABILITY.md
    row 85); a lock
    they hold still does, so a participant of theirs that lives keeps its files.
    """
    now = time.time()
    new = shm_snapshot() - set(before or ())
    new = {n for n in new if _age_s(n, now) >= min_age_s}
    if not new:
        return []
    in_use = shm_in_use(ignore_pids)
    removed: list[str] = []

    def _unlink(name: str) -> None:
        if dry_run:
            removed.append(name)
            return
        with contextlib.suppress(OSError):
            (SHM_DIR / name).unlink()
            removed.append(name)

    def _gone(name: str) -> bool:
        return name in removed or not (SHM_DIR / name).exists()

    # segments and ports first (with their _el lock files), semaphores last
    for name in sorted(n for n in new if not n.startswith('sem.') and not n.endswith('_el')):
        if name in in_use:
            continue
        lock = SHM_DIR / f'{name}_el'
        fd = _try_flock(lock) if lock.exists() else None
        if lock.exists() and fd is None:
            continue                      # a live participant holds it
        try:
            _unlink(name)
            if fd is not None and f'{name}_el' in new:
                _unlink(f'{name}_el')
        finally:
            if fd is not None:
                os.close(fd)
    # lock files whose segment is already gone
    for name in sorted(n for n in new if n.endswith('_el') and not n.startswith('sem.')):
        if name in removed or name in in_use or not _gone(name[:-3]):
            continue
        fd = _try_flock(SHM_DIR / name)
        if fd is not None:
            try:
                _unlink(name)
            finally:
                os.close(fd)
    # sem.fastdds_port<N>_mutex: only once its port segment is gone
    for name in sorted(n for n in new if n.startswith('sem.')):
        base = name[len('sem.'):].removesuffix('_mutex')
        if name in in_use or not _gone(base):
            continue
        _unlink(name)
    return removed
