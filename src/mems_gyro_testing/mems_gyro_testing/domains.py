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
ROS_DOMAIN_IDs leased across processes, and the environment of a leased domain.

Tests, the demo and the bench run on one shared machine, often at the same
time: each graph gets a domain no other cooperating process holds, leased
with an flock(2) on ``$TMPDIR/mems_gyro_ros_domains/domain_<id>.lock``
(``MEMS_GYRO_DOMAIN_LOCK_DIR`` overrides the folder). A crashed run releases
its locks with its process. ID 0, everybody's default, is never used.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import itertools
import os
from pathlib import Path
import tempfile
from typing import Iterable, Mapping, Optional

#: IDs 1..101: the range that is safe for Fast DDS's port mapping on Linux.
TEST_DOMAINS = range(1, 102)

#: Variables that a leased domain sets, also in os.environ for an in-process probe.
ENV_KEYS = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION')

#: Variables that would widen discovery or pin processes, dropped from a leased environment.
DROPPED_KEYS = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'MEMS_GYRO_CPUS')

_lease_counter = itertools.count()


class DomainLease:
    """A ROS_DOMAIN_ID held (flock) until ``release()``."""

    def __init__(self, domain_id: int, fd: int):
        self.domain_id = domain_id
        self._fd: Optional[int] = fd

    def release(self) -> None:
        """Unlock the domain's lock file (idempotent)."""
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


def lock_dir() -> Path:
    """Folder of the lock files, shared by every user of the machine (mode 1777)."""
    path = Path(os.environ.get('MEMS_GYRO_DOMAIN_LOCK_DIR')
                or os.path.join(tempfile.gettempdir(), 'mems_gyro_ros_domains'))
    path.mkdir(parents=True, exist_ok=True)
    with contextlib.suppress(OSError):
        path.chmod(0o1777)
    return path


def lease_domain(domains: Iterable[int] = TEST_DOMAINS, exclude: Iterable[int] = (),
                 start: Optional[int] = None) -> DomainLease:
    """
    Lease an ID of ``domains`` (less ``exclude``) that no cooperating process holds.

    The search starts at ``start``, by default at an offset from the PID and a
    counter, so that two concurrent runs rarely even probe the same IDs.
    """
    excluded = set(exclude)
    ids = [i for i in domains if i not in excluded]
    if not ids:
        raise ValueError('no ROS_DOMAIN_ID to lease: the range is empty once excluded')
    if start is None:
        start = os.getpid() * 7 + next(_lease_counter) * 13
    folder = lock_dir()
    for i in range(len(ids)):
        domain_id = ids[(start + i) % len(ids)]
        fd = os.open(folder / f'domain_{domain_id}.lock', os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EACCES):
                continue
            raise
        os.ftruncate(fd, 0)
        os.write(fd, f'{os.getpid()}\n'.encode())
        return DomainLease(domain_id, fd)
    raise RuntimeError(f'no free ROS_DOMAIN_ID in {ids[0]}..{ids[-1]} (all locked in {folder})')


def ros_env(domain_id: int, base: Optional[Mapping[str, str]] = None, **extra: str) -> dict:
    """
    Environment of a domain's processes: the ID, localhost-only discovery, Fast DDS.

    ``PYTHONFAULTHANDLER`` makes a process that dies of a fatal signal
    (SIGSEGV in a DDS thread, say) print every thread's Python stack to its
    stderr, from the first import on; without it such a death leaves an
    empty stderr and an exit code of -11 (RELIABILITY.md, row 83).

    Built on ``base`` (default os.environ, which carries AMENT_PREFIX_PATH,
    PYTHONPATH and LD_LIBRARY_PATH of the sourced workspace), less the
    variables that would widen discovery or pin the process (``DROPPED_KEYS``);
    ``extra`` comes last.
    """
    env = dict(os.environ if base is None else base)
    for key in DROPPED_KEYS:
        env.pop(key, None)
    env.update({'ROS_DOMAIN_ID': str(domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp', 'PYTHONUNBUFFERED': '1',
                'PYTHONFAULTHANDLER': '1'})
    env.update(extra)
    return env
