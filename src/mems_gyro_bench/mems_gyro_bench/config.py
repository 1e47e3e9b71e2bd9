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
What the bench runs: the cases, their sizes, the targets, and where each case runs.

Sizes are the defaults of ``make bench`` (a run of about 9 minutes) and
``QUICK``'s tiny ones (``bench --quick``: a smoke test of the machinery,
nothing measured). Each case runs in a :func:`sandbox`: a ROS_DOMAIN_ID of
``BENCH_DOMAINS`` leased like the tests', localhost discovery, and the Fast
DDS files it created removed afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from typing import Tuple

from mems_gyro_testing import Sandbox

#: The cases, in the order a round runs them.
ALL_CASES = ('kernel', 'sensor', 'pingpong', 'graph', 'record', 'composed', 'engine', 'ensemble',
             'scale', 'baseline', 'memory', 'profile')
#: Cases a plain ``bench`` leaves out: ``baseline`` runs when ``--baseline REV`` names the code.
OPTIONAL_CASES = ('baseline',)
#: Cases only ``--full`` (``make bench-full``) runs: issue 13 keeps ``make bench`` under 10
#: minutes, and memory's 1,000,000-sample four-process run alone takes 4-6 minutes.
FULL_ONLY_CASES = ('memory',)

#: Domains of the bench's cases (within the tests' 1..101, leased with the same locks).
BENCH_DOMAINS = range(80, 100)


@dataclass(frozen=True)
class Sizes:
    """How long each case runs, and how often."""

    repeats: int = 3
    pingpong_s: float = 3.0             # measured wall seconds of each ping-pong
    pingpong_warmup: int = 500
    graph_duration_s: float = 0.03      # simulated seconds (R1: 36,4xx samples)
    composed_duration_s: float = 0.06
    engine_plain_s: float = 0.03
    engine_fast_s: float = 0.5
    ensemble_members: int = 1000
    ensemble_fast_s: float = 0.05       # 60,700 samples of 1000 gyros: about 1 s on 2 cores
    ensemble_plain_s: float = 0.001
    scale_duration_s: float = 0.015
    scale_ks: Tuple[int, ...] = (1, 2, 4)
    memory_samples: int = 1_000_000
    # wall seconds the memory run may take at most: the 1,000,000 samples down to 1,850 samples/s
    # of the graph (the last machine ran 3,000-4,300); only make bench-full and --cases memory
    # run it, so no budget of the whole bench caps it
    memory_budget_s: float = 600.0
    profile_duration_s: float = 0.01
    profile_engine_s: float = 0.01
    kernel_samples: int = 600_000       # loop samples per timed call of one gyro and the triad
    kernel_repeats: int = 5             # the best of these calls counts
    limits_scale: float = 0.25          # size of the machine's micro-benchmarks
    baseline_fast_s: float = 1.0        # simulated s per kernel call of the before/after case
    baseline_plain_s: float = 0.03      # simulated s per plain-engine call of it
    baseline_calls: int = 3             # calls per tree, engine and round (the best counts)
    sensor_single_s: float = 30.0       # simulated s of a one-axis gyro_sensor run
    sensor_triad_s: float = 10.0        # simulated s of a triad run


QUICK = Sizes(repeats=1, pingpong_s=0.3, pingpong_warmup=50, graph_duration_s=0.002,
              composed_duration_s=0.002, engine_plain_s=0.002, engine_fast_s=0.005,
              ensemble_members=4, ensemble_fast_s=0.002, ensemble_plain_s=0.001,
              scale_duration_s=0.002, scale_ks=(1, 2), memory_samples=4000,
              memory_budget_s=60.0, profile_duration_s=0.002,
              profile_engine_s=0.002, kernel_samples=2000, kernel_repeats=1, limits_scale=0.01,
              baseline_fast_s=0.002, baseline_plain_s=0.002, baseline_calls=1,
              sensor_single_s=0.05, sensor_triad_s=0.02)

#: Figure key -> (comparison, target) that the report checks.
TARGETS = {
    'graph/pingpong_tuned': ('>=', 0.85),
    'graph/pingpong_default': ('>=', 2.5),
    'composed/pingpong_inprocess': ('>=', 1.0),     # issue 13 (the first wave asked 0.8)
    'engine_fast/graph': ('>=', 50.0),
    'ensemble_fast_gyro_samples_per_s': ('>=', 60e6),
    'ensemble_fast/1thread': ('>=', 1.9),
    'single/latency_bound': ('<=', 1.5),
    'single_cpu/latency_bound': ('<=', 1.5),
    'triad/single': ('<=', 2.0),
    'triad_cpu/single_cpu': ('<=', 2.0),
    'recorded/graph': ('>=', 0.75),
    'scale_4/scale_2': ('>=', 1.0),
    'scale_4_cpu/scale_1_cpu': ('<=', 1.15),
}

#: Ping-pong variant -> (arguments of both processes, in one process). The tuned pairs spin
#: their events back to back, as the four-process graph's nodes do once started; the in-process
#: one an event at a time, as the composed runner does (it drains its link after each).
PINGPONG_VARIANTS = {
    'tuned': (['--executor', 'events', '--spin', 'batch', '--raw', '--cpu', '0'], False),
    'tuned_objects': (['--executor', 'events', '--spin', 'batch', '--cpu', '0'], False),
    'default': (['--executor', 'single'], False),
    'inprocess': (['--executor', 'events', '--raw', '--cpu', '0'], True),
}


def sandbox() -> Sandbox:
    """Lease a domain of ``BENCH_DOMAINS`` for one case; its /dev/shm is cleaned at close."""
    return Sandbox(BENCH_DOMAINS)


def display_path(path: str) -> str:
    """
    ``path`` as the report names it: relative to the workspace, never a machine's absolute path.

    An installed parameter file (``.../share/mems_gyro_nodes/config/X``) is the
    workspace's ``config/X``; a path under the current folder (the workspace,
    where ``make bench`` runs) is given relative to it; anything else by its
    file name.
    """
    norm = path.replace(os.sep, '/')
    marker = '/share/mems_gyro_nodes/config/'
    if marker in norm:
        return 'config/' + norm.split(marker, 1)[1]
    if not os.path.isabs(path):
        return norm
    rel = os.path.relpath(path)
    return rel if not rel.startswith('..') else os.path.basename(path)
