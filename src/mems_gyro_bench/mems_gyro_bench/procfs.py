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
What /proc (and the platform) says about the machine and the bench's processes.

CPU time and resident memory of live processes, sampled while a case runs
(every process, also the DDS threads it started), the load average, and the
machine the report describes.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import os
import platform
import subprocess
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from .stats import cpu_over

_CLK_TCK = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100

#: Distributions whose versions the report gives.
VERSIONED = ('ros-rclpy', 'ros-fastdds', 'ros-rmw-fastrtps-cpp', 'numpy', 'numba')


def cpu_seconds(pid: int) -> Optional[float]:
    """Utime + stime of a live process [s]; None once it is gone."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            rest = f.read().rsplit(')', 1)[1].split()
        return (int(rest[11]) + int(rest[12])) / _CLK_TCK
    except (OSError, IndexError, ValueError):
        return None


def context_switches(pid: int) -> Optional[Tuple[int, int]]:
    """
    (voluntary, involuntary) context switches of every thread of a live process; None once gone.

    Summed over ``/proc/PID/task``: the DDS listener threads that take a
    message off the socket wake and sleep as often as the executor does.
    """
    vol = inv = 0
    try:
        tasks = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return None
    for tid in tasks:
        with contextlib.suppress(OSError):
            with open(f'/proc/{pid}/task/{tid}/status') as f:
                for line in f:
                    if line.startswith('voluntary_ctxt_switches:'):
                        vol += int(line.split()[1])
                    elif line.startswith('nonvoluntary_ctxt_switches:'):
                        inv += int(line.split()[1])
    return vol, inv


def rss_kib(pid: int) -> Tuple[Optional[int], Optional[int]]:
    """(VmRSS, VmHWM) of a live process in KiB."""
    rss = hwm = None
    with contextlib.suppress(OSError):
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    rss = int(line.split()[1])
                elif line.startswith('VmHWM:'):
                    hwm = int(line.split()[1])
    return rss, hwm


def sample_cpu(processes: Sequence, until: Callable[[], bool], limit_s: float,
               period_s: float = 0.2) -> List[Tuple[float, float]]:
    """
    Sample the CPU time all ``processes`` (NodeProcess) used, until ``until()`` or the limit.

    Returns [(time.time(), cpu seconds so far)]: the clock of the ROS log
    stamps, so the CPU used between two log lines can be read off; a process
    that has exited counts with its last sample.
    """
    last: Dict[int, float] = {}
    series: List[Tuple[float, float]] = []
    end = time.monotonic() + limit_s
    while not until() and time.monotonic() < end:
        for p in processes:
            if p.is_running():
                c = cpu_seconds(p.pid)
                if c is not None:
                    last[p.pid] = c
        series.append((time.time(), sum(last.values())))
        time.sleep(period_s)
    return series


Series = Dict[str, List[Tuple[float, float]]]


def sample_by_process(processes: Sequence, until: Callable[[], bool], limit_s: float,
                      period_s: float = 0.2) -> Dict[str, Series]:
    """
    Sample each process until ``until()``: {'cpu' | 'voluntary' | 'involuntary': series}.

    Each series is {name: [(time.time(), value)]}: CPU seconds, and the
    context switches of all its threads (a switch is what more gyros on the
    same cores add per loop sample, besides the work itself).
    """
    series: Dict[str, Series] = {key: {p.name: [] for p in processes}
                                 for key in ('cpu', 'voluntary', 'involuntary')}
    end = time.monotonic() + limit_s
    while not until() and time.monotonic() < end:
        for p in processes:
            if not p.is_running():
                continue
            c, sw = cpu_seconds(p.pid), context_switches(p.pid)
            now = time.time()
            if c is not None:
                series['cpu'][p.name].append((now, c))
            if sw is not None:
                series['voluntary'][p.name].append((now, float(sw[0])))
                series['involuntary'][p.name].append((now, float(sw[1])))
        time.sleep(period_s)
    return series


def cpu_by_process(series: Series, t0: float, t1: float) -> Dict[str, float]:
    """CPU seconds of each process between t0 and t1 (nan: too few samples inside)."""
    return {n: cpu_over(s, t0, t1) for n, s in series.items()}


def by_kind(per_process: Dict[str, float]) -> Dict[str, float]:
    """Sum ``{'g1.plant': s, ...}`` over the gyros: ``{'plant': s, ...}``."""
    out: Dict[str, float] = {}
    for name, s in per_process.items():
        kind = name.rsplit('.', 1)[-1]
        if s == s:
            out[kind] = out.get(kind, 0.0) + s
    return out


def loadavg() -> str:
    """Read the 1, 5 and 15 minute load averages as text."""
    try:
        with open('/proc/loadavg') as f:
            return ' '.join(f.read().split()[:3])
    except OSError:
        return '?'


def usable_cpus() -> int:
    """Cores this process may run on."""
    if hasattr(os, 'sched_getaffinity'):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def machine_info() -> Dict:
    """Cores, CPU model, kernel, Python, the ROS and numeric versions, the git revision."""
    info = {'nproc': os.cpu_count(),
            'affinity': (sorted(os.sched_getaffinity(0))
                         if hasattr(os, 'sched_getaffinity') else None),
            'cpu_model': '', 'kernel': platform.release(), 'python': platform.python_version()}
    with contextlib.suppress(OSError):
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    info['cpu_model'] = line.split(':', 1)[1].strip()
                    break
    for pkg in VERSIONED:
        try:
            info[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            info[pkg] = 'not installed (pip)'
    try:
        info['git'] = subprocess.run(['git', 'describe', '--always', '--dirty'],
                                     capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        info['git'] = ''
    return info
