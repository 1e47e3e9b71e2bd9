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
The native stacks of a bench process that died of a signal, from its core dump.

faulthandler prints the Python stacks of a process that segfaults, but the
one fault the bench keeps meeting (RELIABILITY.md, row 83) is in a native
Fast DDS thread, which Python does not know: its stack is only in a core
dump.  The bench lets its processes dump core where the machine writes
cores to the process's working directory (the bench's own; a
``core_pattern`` that pipes to a crash handler is left alone), and after a
case whose process died of a signal, ``gdb`` prints every thread's native
stack from each new core into the case's log folder; the core, hundreds of
MB, is deleted.
"""

from __future__ import annotations

import glob
import os
import re
import resource
import shutil
import subprocess
import sys
from typing import List, Optional

from mems_gyro_nodes.teardown_watch import GDB_ALL_STACKS

#: the signals whose default action dumps core
CORE_SIGNALS = (4, 6, 7, 8, 11)     # SIGILL, SIGABRT, SIGBUS, SIGFPE, SIGSEGV
GDB_TIMEOUT_S = 120.0


def cores_go_to_cwd(pattern_file: str = '/proc/sys/kernel/core_pattern') -> bool:
    """Whether this machine writes a core into the dying process's working directory."""
    try:
        with open(pattern_file) as f:
            pattern = f.read().strip()
    except OSError:
        return False
    return bool(pattern) and not pattern.startswith('|') and '/' not in pattern


def allow_core_dumps() -> bool:
    """Let this process's children dump core (its soft limit up to the hard one); whether on."""
    if not cores_go_to_cwd():
        return False
    soft, hard = resource.getrlimit(resource.RLIMIT_CORE)
    if hard == 0:
        return False
    if soft != hard:
        resource.setrlimit(resource.RLIMIT_CORE, (hard, hard))
    return True


#: the names a plain ``core_pattern`` gives (``core``, ``core.<pid>``): nothing else is read or
#: deleted, whatever else in the working directory starts with "core"
_CORE_NAME = re.compile(r'core(\.\d+)?')


def new_cores(since: float, where: Optional[str] = None) -> List[str]:
    """Core files in ``where`` (the working directory) written at or after ``since``."""
    found = []
    for path in glob.glob(os.path.join(where or os.getcwd(), 'core*')):
        try:
            if (_CORE_NAME.fullmatch(os.path.basename(path)) and os.path.isfile(path)
                    and os.path.getmtime(path) >= since):
                found.append(path)
        except OSError:     # pragma: no cover - removed meanwhile
            continue
    return sorted(found)


def save_stacks(codes: dict, since: float, log_dir: str,
                executable: Optional[str] = None) -> List[str]:
    """
    Write the native stacks of the cores of a run's processes that died of a signal.

    ``codes`` are the processes' exit codes (``-11``: SIGSEGV); with none
    killed by a core-dumping signal, nothing is read.  Each new core gives
    ``native-stack-<n>.txt`` in ``log_dir`` (gdb's ``thread apply all bt``,
    its first line names the command that dumped it), and is deleted.
    Returns the files written; without gdb, none.
    """
    if not any(c is not None and c < 0 and -c in CORE_SIGNALS for c in codes.values()):
        return []
    gdb = shutil.which('gdb')
    if gdb is None:
        return []
    exe = executable or os.path.realpath(sys.executable)
    written = []
    for i, core in enumerate(new_cores(since)):
        out = os.path.join(log_dir, f'native-stack-{i}.txt')
        try:
            res = subprocess.run([gdb, *GDB_ALL_STACKS, exe, core],
                                 capture_output=True, text=True, timeout=GDB_TIMEOUT_S)
            text = res.stdout + res.stderr
        except (OSError, subprocess.TimeoutExpired) as exc:  # pragma: no cover - the run's
            text = f'gdb could not read {core}: {exc}'     # own error must still be raised
        finally:
            os.remove(core)
        os.makedirs(log_dir, exist_ok=True)
        with open(out, 'w') as f:
            f.write(text)
        written.append(out)
    return written


def failure(what: str, codes: dict, group) -> str:
    """
    Word a failed run's error: its exit codes, and where its native stacks are.

    ``group`` is the run's ProcessGroup: a core written since it was made is
    the run's, and the stacks go to its log folder.
    """
    stacks = save_stacks(codes, group.created, str(group.log_dir))
    where = f' (native stacks: {", ".join(os.path.relpath(p) for p in stacks)})' if stacks else ''
    return f'{what} failed or timed out: {codes}{where}'
