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
Case 9, gyro_sensor as a live ROS sensor: its real-time factor, and its cost over the bare kernel.

Issue 9 asks one axis at R1 to run at >= 10 x real time on one core, the
triad at >= 3 x, publishing ``imu/data_raw`` through ROS at 200 Hz and at
1 kHz, and the node's physics rate at >= 0.8 x the bare kernel on the same
parameters.  Each run starts :mod:`.imu_counter` (a consumer in another
process, on the other core), then ``gyro_sensor`` pinned with ``MEMS_GYRO_CPUS``
(every thread of it, the DDS ones too; the layouts below), R1 with noise, the
scenario source, in wall-clock mode asked for ``sensor.real_time_factor``
1e6: the pacer's target is always ahead, so the node simulates as fast as it
can, as a user asking for a long record does.  (With ``use_sim_time`` it
would follow a /clock publisher and the figure would be that publisher's
speed as much as the node's.)  ``wait_for_observers: 1`` starts the loop
once the consumer is matched.

The real-time factor is the consumer's: simulated time between the first and
the last stamp received over the wall time between their arrivals, every
message counted (the count must be the run's).  Beside it the same per CPU
second of the node's process over that span (what it would reach with the
core to itself), and the node's loop samples per wall second over the bare
kernel's: ``fast_engine.LoopStream`` of case 0 (one gyro or the triad) on the
node's core, timed just before and just after the node's run, their mean.
A shared machine's cores can change speed on their own
(:meth:`.kernel_case.KernelBench.stream_ns_on`; the row ``bare_after/before``
shows by how much during each run), so a kernel timed once per round, on
whichever core, is no measure of a node pinned to core 0.

Each run goes twice, in two layouts of the node's threads. "One core": every
thread on core 0, as issue 9's "on one core" asks of the real-time factor;
the DDS writes then take the kernel's core (one per message: at 1 kHz a
single axis loses most of its speed to them). "Two cores": the
kernel thread on core 0 (``sensor.kernel_cpu``,
:class:`mems_gyro_core.kernel_thread.KernelThread`), the node's ROS work on
core 1 beside the consumer (``MEMS_GYRO_CPUS=1``), which is what "ROS
overhead on the physics rate" measures: the ``/ bare`` target holds there.
"""

from __future__ import annotations

import json
import os
import re
import sys
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from mems_gyro_testing import ProcessGroup, ros_args, ros_env

from . import native_stacks
from .config import display_path, sandbox
from .graph_case import command_text
from .procfs import sample_cpu
from .stats import cpu_over

#: the sensor's (kernel's) core and the consumer's
NODE_CPU, CONSUMER_CPU = 0, 1
#: the node's threads: all on NODE_CPU, or the kernel thread there and the rest on CONSUMER_CPU
ONE_CORE, TWO_CORES = 'one_core', 'two_cores'
#: (axes, imu/data_raw rate [Hz], layout) of the runs of one round
RUNS: Tuple[Tuple[int, int, str], ...] = tuple(
    (axes, rate, layout) for layout in (ONE_CORE, TWO_CORES)
    for axes, rate in ((1, 200), (1, 1000), (3, 200), (3, 1000)))
#: issue 9's real-time factors
RTF_TARGET = {1: 10.0, 3: 3.0}
NODE_OVER_BARE_TARGET = 0.8

_LOOP_HZ = re.compile(r'(\d+) gyro\(s\) at ([\d.]+) Hz loop')
#: the node's done line: the share of its run the kernel thread spent computing
_BUSY = re.compile(r'kernel thread busy ([\d.]+) of its run')


def key(axes: int, rate_hz: int, layout: str = ONE_CORE) -> str:
    """Figure key prefix of one run."""
    return f'sensor_{axes}ax_{rate_hz}hz' + ('' if layout == ONE_CORE else '_2cores')


def _name(axes: int) -> str:
    return 'one axis' if axes == 1 else 'triad'


def _targets() -> Dict[str, Tuple[str, float]]:
    out = {}
    for axes, rate, layout in RUNS:
        k = key(axes, rate, layout)
        if layout == ONE_CORE:
            for name in ('_rtf', '_cpu_rtf'):
                out[k + name] = ('>=', RTF_TARGET[axes])
        else:
            out[k + '/bare'] = ('>=', NODE_OVER_BARE_TARGET)
    return out


def _rows() -> Tuple[Tuple[str, str, str], ...]:
    out: List[Tuple[str, str, str]] = []
    for axes, rate, layout in RUNS:
        k, what = key(axes, rate, layout), f'gyro_sensor, {_name(axes)}, imu/data_raw at {rate} Hz'
        bare = [('9 gyro_sensor', f'{k}_bare_after/before',
                 f'{what}: the bare kernel on core {NODE_CPU} after the run / before it '
                 '[wall time per sample]'),
                ('9 gyro_sensor', f'{k}_delivered',
                 f'{what}: messages received / published (a consumer on core {CONSUMER_CPU})')]
        if layout == ONE_CORE:
            out += [('9 gyro_sensor', f'{k}_rtf',
                     f'{what}: real-time factor, one core [simulated s per wall s]'),
                    ('9 gyro_sensor', f'{k}_cpu_rtf',
                     f'{what}: simulated s per CPU s of the node'),
                    ('9 gyro_sensor', f'{k}/bare',
                     f'{what}, one core: loop samples/s / bare LoopStream ({_name(axes)}), '
                     'same round'),
                    ('9 gyro_sensor', f'{k}_cpu/bare', f'{what}: the same per CPU second of each')]
        else:
            out += [('9 gyro_sensor', f'{k}/bare',
                     f'{what}, kernel thread on core {NODE_CPU}, ROS on core {CONSUMER_CPU}: loop '
                     f'samples/s / bare LoopStream ({_name(axes)}), same round'),
                    ('9 gyro_sensor', f'{k}_rtf',
                     f'{what}, two cores: real-time factor [simulated s per wall s]'),
                    ('9 gyro_sensor', f'{k}_kernel_busy',
                     f'{what}, two cores: share of the run the kernel thread computed (the '
                     "node's own measure, in one process)"),
                    ('9 gyro_sensor', f'{k}_cores',
                     f'{what}, two cores: CPU s of the node per wall s')]
        out += bare
    return tuple(out)


TARGETS = _targets()
ROWS = _rows()
#: figure key -> key of its per-round fraction of the bound (the bare kernel's latency bound)
BOUND_OF = {f'{key(a, r, lay)}_rtf': f'{key(a, r, lay)}_of_bound' for a, r, lay in RUNS}


def overrides(axes: int, rate_hz: int, duration_s: float,
              layout: str = ONE_CORE) -> Dict[str, object]:
    """Parameters of one run on top of the parameter file."""
    out: Dict[str, object] = {
        'sensor.axes': axes, 'imu.rate_hz': float(rate_hz),
        'sensor.duration_s': float(duration_s), 'sensor.real_time_factor': 1e6,
        'noise.enabled': True, 'wait_for_observers': 1}
    if layout == TWO_CORES:
        out['sensor.kernel_cpu'] = NODE_CPU
    return out


def node_cpus(layout: str) -> int:
    """Give the core MEMS_GYRO_CPUS gives the node's threads (the kernel thread pins itself)."""
    return NODE_CPU if layout == ONE_CORE else CONSUMER_CPU


def consumer_argv(expect: int, rate_hz: int) -> List[str]:
    """Build the consumer's command: count ``expect`` messages, check the stamps' period."""
    return [sys.executable, '-m', 'mems_gyro_bench.imu_counter', '--expect', str(expect),
            '--period-ns', str(round(1e9 / rate_hz)), '--cpu', str(CONSUMER_CPU),
            '--idle-first', '600', '--idle', '10']


def figures(tally: Dict, expect: int, cpu_s: float, loop_hz: float,
            bare: Tuple[Optional[float], Optional[float]] = (None, None),
            chain_ns: Optional[float] = None) -> Dict[str, float]:
    """
    One run's figures from the consumer's tally and the node's CPU seconds over its span.

    ``bare``: (wall, CPU) ns per sample of the bare kernel on the same gyros (case 0).
    """
    wall = tally['last_wall'] - tally['first_wall']
    simulated = (tally['last_stamp_ns'] - tally['first_stamp_ns']) * 1e-9
    rtf = simulated / wall if wall > 0 else float('nan')
    cpu_rtf = simulated / cpu_s if cpu_s > 0 else float('nan')
    out = {'rtf': rtf, 'cpu_rtf': cpu_rtf,
           'delivered': tally['count'] / expect if expect else float('nan'),
           'irregular': float(tally.get('irregular', 0)), 'loop_hz': loop_hz,
           'samples_per_s': rtf * loop_hz, 'wall_s': wall,
           'kernel_busy': tally.get('kernel_busy', float('nan')),
           'cores': cpu_s / wall if wall > 0 else float('nan')}
    if bare[0]:
        out['/bare'] = rtf * loop_hz * bare[0] * 1e-9
    if bare[1]:
        out['_cpu/bare'] = cpu_rtf * loop_hz * bare[1] * 1e-9
    if chain_ns:
        out['of_bound'] = rtf * loop_hz * chain_ns * 1e-9
    return out


def run_sensor(params: str, axes: int, rate_hz: int, duration_s: float,
               log_dir: str, layout: str = ONE_CORE) -> Tuple[Dict, float, float, List[str]]:
    """One gyro_sensor run with its consumer: (tally, node CPU s over the span, loop Hz, cmds)."""
    expect = int(round(duration_s * rate_hz))
    ov = overrides(axes, rate_hz, duration_s, layout)
    cpus = node_cpus(layout)
    with sandbox() as box:
        group = ProcessGroup(log_dir)
        try:
            consumer = group.start_process(consumer_argv(expect, rate_hz),
                                           env=ros_env(box.domain_id), name='imu_counter')
            node = group.start_node('gyro_sensor', args=ros_args(params, ov),
                                    env=ros_env(box.domain_id, MEMS_GYRO_CPUS=str(cpus)),
                                    name='gyro_sensor')
            limit = 900.0 + 10.0 * duration_s
            series = sample_cpu([node], lambda: not consumer.is_running(), limit)
            result = consumer.wait(timeout=60.0)
            node_rc = node.wait(timeout=60.0).returncode
            lines = [ln for ln in result.stdout.splitlines() if ln.startswith('{')]
            if node_rc != 0 or not lines:
                codes = {'gyro_sensor': node_rc, 'imu_counter': result.returncode}
                raise RuntimeError(
                    native_stacks.failure(f'gyro_sensor run ({axes} axes, {rate_hz} Hz)', codes,
                                          group) + '\n' + group.report())
            tally = json.loads(lines[-1])
            log = node.log_text()
            m = _LOOP_HZ.search(log)
            loop_hz = float(m.group(2)) if m else float('nan')
            busy = _BUSY.search(log)
            tally['kernel_busy'] = float(busy.group(1)) if busy else float('nan')
            cpu_s = cpu_over(series, tally['first_wall'], tally['last_wall'])
        finally:
            group.stop_all()
    shown = ros_args(display_path(params), ov)
    cmds = [' '.join(consumer_argv(expect, rate_hz)).replace(sys.executable, 'python'),
            command_text('gyro_sensor', shown, cpus)]
    return tally, cpu_s, loop_hz, cmds


class SensorBench:
    """The gyro_sensor runs of one round, against the bare kernel of the same round."""

    def __init__(self, params: str, durations: Dict[int, float], ncpu: int = 2):
        self.params = params
        self.durations = durations      # axes -> simulated seconds of a run
        self.ncpu = ncpu
        self.commands: Dict[str, List[str]] = {}

    def measure(self, v: Dict[str, float], logs: str,
                runs: Sequence[Tuple[int, int, str]] = RUNS,
                bare_on_core: Optional[Callable[[int, int], Tuple[float, float]]] = None
                ) -> None:
        """
        Every run of the round into ``v``.

        ``bare_on_core(axes, cpu)``: (wall, CPU) ns per sample of the bare kernel
        on that core (case 0's ``stream_ns_on``), timed around each run; without
        it, ``single_ns``/``triad_ns`` of case 0 if there.
        """
        for axes, rate, layout in runs:
            k = key(axes, rate, layout)
            d = self.durations[axes]
            which = 'single' if axes == 1 else 'triad'
            before = bare_on_core(axes, NODE_CPU) if bare_on_core else None
            tally, cpu_s, loop_hz, cmds = run_sensor(self.params, axes, rate, d,
                                                     os.path.join(logs, k), layout)
            if before is not None:
                after = bare_on_core(axes, NODE_CPU)
                bare = ((before[0] + after[0]) / 2.0, (before[1] + after[1]) / 2.0)
                v[f'{k}_bare_ns'], v[f'{k}_bare_cpu_ns'] = bare
                v[f'{k}_bare_after/before'] = after[0] / before[0]
            else:
                bare = (v.get(f'{which}_ns'), v.get(f'{which}_cpu_ns'))
            self.commands.setdefault(k, cmds)
            f = figures(tally, int(round(d * rate)), cpu_s, loop_hz, bare,
                        v.get('limit_chain_ns_per_sample'))
            for name, value in f.items():
                v[k + name if name[0] in '/_' else f'{k}_{name}'] = value


def findings(m: Dict[str, float], load: str = '') -> List[str]:
    """Say what each gyro_sensor run that misses a target shows (medians ``m`` of a run)."""
    notes = []
    for axes, rate, layout in RUNS:
        k = key(axes, rate, layout)
        if f'{k}_rtf' not in m:
            continue
        if layout == TWO_CORES:
            notes += _two_core_finding(m, axes, rate)
            continue
        target = RTF_TARGET[axes]
        rtf, cpu_rtf = m[f'{k}_rtf'], m[f'{k}_cpu_rtf']
        bare, cpu_bare = m.get(f'{k}/bare', float('nan')), m.get(f'{k}_cpu/bare', float('nan'))
        if rtf >= target and cpu_rtf >= target and not bare < NODE_OVER_BARE_TARGET:
            continue
        text = (f'gyro_sensor, {_name(axes)} at {rate} Hz, one core: real-time factor '
                f'{rtf:.2f} in wall time, {cpu_rtf:.2f} per CPU second of the node (target >= '
                f"{target:g}); loop rate {bare:.2f} of the bare kernel's ({cpu_bare:.2f} in CPU "
                'time). ')
        if cpu_rtf > 1.2 * rtf:
            text += (f"It had {rtf / cpu_rtf:.0%} of its core (load average at the rounds' "
                     f"starts: {load}): the wall figure is the machine's share. ")
        bare_cpu = (m.get(f'{k}_bare_cpu_ns')
                    or m.get('single_cpu_ns' if axes == 1 else 'triad_cpu_ns'))
        hz = m.get(f'{k}_loop_hz')
        if bare_cpu and hz and cpu_rtf == cpu_rtf:
            kernel_s = hz * bare_cpu * 1e-9            # kernel CPU s per simulated s
            extra_us = (1.0 / cpu_rtf - kernel_s) / rate * 1e6
            text += (f'Per simulated second the node spends {1.0 / cpu_rtf:.3f} CPU s (all its '
                     f'threads), the bare kernel {kernel_s:.3f}: the rest is ROS, message '
                     "packing and the node's own loop, "
                     f'{extra_us:.0f} us per imu/data_raw message if it were all per message.')
        notes.append(text)
    return notes


def _two_core_finding(m: Dict[str, float], axes: int, rate: int) -> List[str]:
    """Say what a two-core run below the ``/ bare`` target shows, beside its one-core twin."""
    k = key(axes, rate, TWO_CORES)
    bare = m.get(f'{k}/bare', float('nan'))
    if not bare < NODE_OVER_BARE_TARGET:
        return []
    one = m.get(f'{key(axes, rate)}/bare', float('nan'))
    return [f'gyro_sensor, {_name(axes)} at {rate} Hz, kernel thread on core {NODE_CPU} and ROS '
            f"on core {CONSUMER_CPU}: loop rate {bare:.2f} of the bare kernel's (target >= "
            f'{NODE_OVER_BARE_TARGET:g}; on one core {one:.2f}); the node kept '
            f'{m.get(k + "_cores", float("nan")):.2f} cores busy, and its kernel thread '
            f'computed {m.get(k + "_kernel_busy", float("nan")):.0%} of the run (the rest it '
            'waited for the hand-over to the publisher, or for the executor between ticks): '
            "the ratio's remainder is the kernel's speed in the node's process against the "
            "bench's."]


def method(r) -> List[str]:
    """Write the Method section's paragraph on this case (``r``: the run's Results)."""
    if 'sensor' not in r.cases:
        return []
    s = r.sizes
    return [
        f'- gyro_sensor (case 9): each round runs one axis for {s.sensor_single_s:g} s simulated '
        f'and the triad for {s.sensor_triad_s:g} s, each publishing imu/data_raw at 200 Hz and at '
        '1 kHz: R1 with noise, scenario source, wall-clock mode asked for '
        '`sensor.real_time_factor` 1e6 (never paced: the node runs flat out), '
        f'`wait_for_observers: 1`, in two layouts: every thread on core {NODE_CPU} '
        f'(`MEMS_GYRO_CPUS={NODE_CPU}`: one core, where the real-time factors are held), and the '
        f'kernel thread on core {NODE_CPU} with the ROS work on core {CONSUMER_CPU} '
        f'(`MEMS_GYRO_CPUS={CONSUMER_CPU}`, `sensor.kernel_cpu:={NODE_CPU}`: two cores, where the '
        '"/ bare" target is held: it measures what ROS costs the physics); the '
        f'consumer (`python -m mems_gyro_bench.imu_counter`) on core {CONSUMER_CPU} counts every '
        'message and checks each stamp follows the last by one period. Real-time factor: '
        'simulated time between the first and the last stamp received over the wall time between '
        "their arrivals; per CPU second: the same over the node process's utime + stime "
        '(/proc) in that span; "/ bare": the loop samples per second of the node over the bare '
        f"kernel's (LoopStream of case 0 on core {NODE_CPU}, timed just before and just after "
        'each run, their mean, as a core can change speed on its own: the row "the bare kernel '
        'on core 0 after the run / before it" shows by how much).',
        '']
