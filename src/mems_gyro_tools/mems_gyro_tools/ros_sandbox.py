"""Sandbox of one bench case: its own ROS_DOMAIN_ID, localhost discovery, and /dev/shm clean-up.

A copy of the logic of the workspace's test harness (``test/graph_harness.py``:
``lease_domain_id``, ``shm_snapshot``, ``cleanup_shm``), so that the
installed tools package does not import from ``test/``.  Domain IDs are
leased with an flock(2) on the same lock files the tests use
(``$TMPDIR/mems_gyro_ros_domains/domain_<id>.lock``), so a bench never shares
a domain with a concurrently running test.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import re
import tempfile
from pathlib import Path
from typing import Iterable, Mapping, Optional

BENCH_DOMAINS = range(80, 100)


class DomainLease:
    """A ROS_DOMAIN_ID held (flock) until ``release()``."""

    def __init__(self, domain_id: int, fd: int):
        self.domain_id = domain_id
        self._fd: Optional[int] = fd

    def release(self) -> None:
        if self._fd is not None:
            try:
                fcntl.flock(self._fd, fcntl.LOCK_UN)
            finally:
                os.close(self._fd)
                self._fd = None

    def __enter__(self) -> 'DomainLease':
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _lock_dir() -> Path:
    d = os.environ.get('MEMS_GYRO_DOMAIN_LOCK_DIR') or os.path.join(tempfile.gettempdir(), 'mems_gyro_ros_domains')
    path = Path(d)
    path.mkdir(parents=True, exist_ok=True)
    with contextlib.suppress(OSError):
        path.chmod(0o1777)
    return path


def lease_domain(domains: Iterable[int] = BENCH_DOMAINS, start: int = 0) -> DomainLease:
    """Lease a domain ID from ``domains`` that no cooperating process holds."""
    ids = list(domains)
    lock_dir = _lock_dir()
    for i in range(len(ids)):
        domain_id = ids[(start + i) % len(ids)]
        fd = os.open(lock_dir / f'domain_{domain_id}.lock', os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EACCES):
                continue
            raise
        os.ftruncate(fd, 0)
        os.write(fd, f'{os.getpid()}\n'.encode())
        return DomainLease(domain_id, fd)
    raise RuntimeError(f'no free ROS_DOMAIN_ID in {ids[0]}..{ids[-1]} (all locked in {lock_dir})')


def ros_env(domain_id: int, base: Optional[Mapping[str, str]] = None, **extra: str) -> dict:
    """Environment of a case's processes: the domain, localhost-only discovery, Fast DDS."""
    env = dict(os.environ if base is None else base)
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.pop('ROS_STATIC_PEERS', None)
    env.pop('MEMS_GYRO_CPUS', None)
    env.update({'ROS_DOMAIN_ID': str(domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp', 'PYTHONUNBUFFERED': '1'})
    env.update(extra)
    return env


# ---------------------------------------------------------------------------
# Fast DDS shared memory (as test/graph_harness.py)
# ---------------------------------------------------------------------------
SHM_DIR = Path('/dev/shm')
_SHM_RX = re.compile(r'^(sem\.)?(fastdds|fastrtps)_')


def shm_snapshot() -> set[str]:
    """Names of the Fast DDS files in /dev/shm now."""
    try:
        return {n for n in os.listdir(SHM_DIR) if _SHM_RX.match(n)}
    except FileNotFoundError:
        return set()


def _shm_names_of_pid(pid: str, prefix: str = str(SHM_DIR) + '/') -> set[str]:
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
    return _shm_names_of_pid(str(pid))


def _shm_in_use() -> set[str]:
    """/dev/shm names mapped or held open by any live process."""
    used: set[str] = set()
    for pid in os.listdir('/proc'):
        if pid.isdigit():
            used |= _shm_names_of_pid(pid)
    return used


def _try_flock(path: Path) -> Optional[int]:
    """fd holding an exclusive flock on ``path``; None if another process holds
    it (Fast DDS keeps ``<segment>_el`` flocked while the segment is alive)."""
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


def cleanup_shm(before: set[str]) -> list[str]:
    """Remove the Fast DDS files created since ``before`` that no live process
    uses any more; returns the names removed.

    A file counts as used while any process maps it or holds it open, or while
    its ``<name>_el`` lock file is flocked (Fast DDS's own liveness mark, the
    one ``fastdds shm clean`` checks); the lock is held while removing.
    """
    new = shm_snapshot() - before
    if not new:
        return []
    in_use = _shm_in_use()
    removed: list[str] = []

    def _unlink(name: str) -> None:
        with contextlib.suppress(OSError):
            (SHM_DIR / name).unlink()
            removed.append(name)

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
    for name in sorted(n for n in new if n.endswith('_el') and not n.startswith('sem.')):
        if name in removed or name in in_use or (SHM_DIR / name[:-3]).exists():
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
        if name in in_use or (SHM_DIR / base).exists():
            continue
        _unlink(name)
    return removed
