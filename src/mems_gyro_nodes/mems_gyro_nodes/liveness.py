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
Same-host liveness of the loop nodes: a lock each node holds while its process lives.

DDS learns that a peer died only when the peer's participant lease runs
out.  A lease short enough to see a ``kill -9`` within a second also runs
out for a live process that a loaded machine starves of CPU for a second
(seen here: force_balance dropped a live adaptive_addon mid-run, and the
samples in flight to it were lost), so the lease is long
(:mod:`mems_gyro_nodes.dds_profile`) and death on one host is seen through
the kernel instead: every loop node holds an exclusive ``flock(2)`` on a
file named after its domain, namespace and node name, and the kernel
releases it the instant the process ends, however it ends (exit, crash,
``kill -9``, OOM killer).  A peer whose lock was held when the run started
and is free now has died.  A stopped (SIGSTOP) or stuck process keeps its
lock: the lease and the watchdog see those.  A peer on another host has no
lock here; the lease alone covers it.

``MEMS_GYRO_LIVENESS_DIR`` moves the folder (default
``$TMPDIR/mems_gyro_alive``); it must be one file system for every process
of a graph on this host.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
from pathlib import Path
import tempfile
import time
from typing import Optional

DIR_ENV = 'MEMS_GYRO_LIVENESS_DIR'
#: how long a node retries its own lock: a peer's check holds it for microseconds
ACQUIRE_RETRY_S = 1.0


def lock_dir() -> Path:
    """Folder of the nodes' lock files, shared by every user of the machine."""
    return Path(os.environ.get(DIR_ENV) or os.path.join(tempfile.gettempdir(), 'mems_gyro_alive'))


def lock_path(domain_id: int, namespace: str, name: str) -> Path:
    """Lock file of node ``name`` in ``namespace`` on ``domain_id``."""
    ns = namespace.strip('/').replace('/', '.') or '_'
    return lock_dir() / str(int(domain_id)) / ns / f'{name}.lock'


def _make_dirs(path: Path) -> None:
    """Create the folders of ``path``, each open to every user (mode 1777, as /tmp)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    base, folder = lock_dir(), path.parent
    while True:
        with contextlib.suppress(OSError):   # another user's folder: already open
            folder.chmod(0o1777)
        if folder == base or base not in folder.parents:
            return
        folder = folder.parent


class LivenessLock:
    """The lock of one node: taken before its loop endpoints exist, held until it ends."""

    def __init__(self, path: Path):
        self.path = path
        self._fd: Optional[int] = None

    @property
    def held(self) -> bool:
        """Whether this process holds the lock."""
        return self._fd is not None

    def acquire(self, retry_s: float = ACQUIRE_RETRY_S) -> bool:
        """
        Take the lock; False if another live process holds it (a node of the same name).

        A peer checking the lock holds it shared for a moment: that is retried.
        """
        _make_dirs(self.path)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        end = time.monotonic() + retry_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError as exc:
                if exc.errno not in (errno.EWOULDBLOCK, errno.EACCES) or time.monotonic() > end:
                    os.close(fd)
                    return False
                time.sleep(0.005)
        os.ftruncate(fd, 0)
        os.write(fd, f'{os.getpid()}\n'.encode())
        self._fd = fd
        return True

    def release(self) -> None:
        """Remove the file and drop the lock (idempotent); a normal end leaves nothing."""
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self._fd)
        self._fd = None


def is_held(path: Path) -> Optional[bool]:
    """
    Tell whether a live process holds the lock at ``path``.

    True: held; False: the file is there but its holder is gone; None: no
    file (the node never ran on this host, or ended normally).
    """
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError as exc:
        if exc.errno in (errno.EWOULDBLOCK, errno.EACCES):
            return True
        raise
    finally:
        os.close(fd)       # closing drops the shared lock taken, if it was
    return False
