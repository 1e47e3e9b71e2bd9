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
How fast the machine runs one fixed piece of work, now: the check on the bench's own ratios.

A ratio of two runs side by side holds only while the machine runs both at
one speed. On a shared virtual machine it need not: the same pure-Python
loop, pinned to one core, took 108 to 226 ms of its thread's CPU time
within minutes here (2026-12-24), with no steal time counted, and in the
slow runs of the recorded graph every process (the recorder too) spent a
third or more CPU per loop sample than in the fast ones. So before every case of a round the
bench runs this probe on each core, and the round's figures say how far
the machine's own speed moved: a ratio that misses its target by less than
that spread may be the machine's.
"""

from __future__ import annotations

import contextlib
import os
import time
from typing import Dict, Iterable, List, Optional

#: iterations of the fixed loop: 27-50 ms on one core of this machine (its bench-full probes)
WORK = 500_000
#: the spread (slowest / fastest probe of a round) from which a finding names it
NOTED_SPREAD = 1.15


def workload_ms(work: int = WORK) -> float:
    """Give the thread CPU time of the fixed loop on the calling thread [ms]."""
    t = time.thread_time()
    x = 0
    for i in range(work):
        x += i * i % 7
    return 1e3 * (time.thread_time() - t)


def probe(cpus: Iterable[int], work: int = WORK) -> float:
    """Give the fixed loop's mean time over ``cpus``, run pinned to each in turn [ms]."""
    cpus = list(cpus)
    try:
        was: Optional[set] = os.sched_getaffinity(0)
    except OSError:   # pragma: no cover - no affinity: run where the thread is
        was, cpus = None, [None]
    times = []
    try:
        for cpu in cpus:
            if cpu is not None:
                with contextlib.suppress(OSError):   # a core gone offline: skip it
                    os.sched_setaffinity(0, {cpu})
            times.append(workload_ms(work))
    finally:
        if was is not None:
            os.sched_setaffinity(0, was)
    return sum(times) / len(times)


def round_figures(v: Dict[str, float], cases: List[str]) -> None:
    """Put the round's slowest and fastest probe, and their ratio, into ``v``."""
    probes = [v[f'machine_ms_before_{c}'] for c in cases if f'machine_ms_before_{c}' in v]
    if probes:
        v['machine_ms_fastest'] = min(probes)
        v['machine_ms_slowest'] = max(probes)
        v['machine_spread'] = max(probes) / min(probes)


def findings(rounds: List[Dict[str, float]]) -> List[str]:
    """Say, when the machine's speed moved more than ``NOTED_SPREAD`` within a round, how far."""
    moved = [(r + 1, v) for r, v in enumerate(rounds)
             if v.get('machine_spread', 1.0) >= NOTED_SPREAD]
    if not moved:
        return []
    parts = [f'round {r}: {v["machine_ms_fastest"]:.0f}..{v["machine_ms_slowest"]:.0f} ms '
             f'({v["machine_spread"]:.2f} x)' for r, v in moved]
    return ["The machine's own speed moved within a round: the fixed workload probed before "
            f'each case took {"; ".join(parts)}. A ratio of two runs of such a round that '
            "misses its target by less than that spread may be the machine's, not the code's "
            '(`machine_ms_before_<case>` in results.json says which runs it fell between).']
