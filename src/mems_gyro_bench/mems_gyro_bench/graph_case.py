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
Cases 2, 3 and 6: the four-process graph, the composed graph, K namespaced gyros.

Graph rates are the plant's: its loop samples over the wall time between its
``started:`` log line (its start gate opens; sample 0 follows) and its
``done:`` line (after the last sample), from the ROS log stamps of the two
lines; with K gyros, all plants' samples over the span from the first start
to the last end. The CPU time of every process of the graph is sampled
meanwhile, process by process (:func:`mems_gyro_bench.procfs.sample_by_process`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import re
import shlex
import sys
from typing import Dict, List, Optional, Sequence, Tuple

from mems_gyro_testing import GRAPH_NODES, ProcessGroup, ros_args, ros_env, Sandbox

from . import native_stacks
from .config import display_path, sandbox
from .procfs import by_kind, cpu_by_process, sample_by_process

_STARTED = re.compile(r'\[(\d+\.\d+)\] \[([^\]]+)\]: started:')
_DONE = re.compile(r'\[(\d+\.\d+)\] \[([^\]]+)\]: done: (\d+) samples in ([\d.]+) s wall')


@dataclass
class PlantRun:
    """One plant's run, from its log: samples and the ROS log stamps of start and end."""

    node: str
    samples: int
    started: float
    done: float
    wall_reported: float

    @property
    def wall(self) -> float:
        """Wall seconds between the ``started:`` and ``done:`` lines."""
        return self.done - self.started

    @property
    def rate(self) -> float:
        """Loop samples per wall second."""
        return self.samples / self.wall if self.wall > 0 else float('nan')


def plant_runs(text: str) -> List[PlantRun]:
    """Every plant run whose ``started:`` and ``done:`` lines are in ``text``."""
    started = {m.group(2): float(m.group(1)) for m in _STARTED.finditer(text)
               if m.group(2).endswith('plant')}
    out = []
    for m in _DONE.finditer(text):
        node = m.group(2)
        if node.endswith('plant') and node in started:
            out.append(PlantRun(node, int(m.group(3)), started[node], float(m.group(1)),
                                float(m.group(4))))
    return out


@dataclass
class GraphResult:
    """The plants' runs of one graph case, its commands, and the CPU its processes used."""

    plants: List[PlantRun]
    processes: List[Tuple[str, int]] = field(default_factory=list)  # (name, pid)
    commands: List[str] = field(default_factory=list)
    cpu_s: float = float('nan')   # CPU seconds of all the graph's processes over the loop span
    cpu_by_kind: Dict[str, float] = field(default_factory=dict)   # the same per node kind
    hung_at_exit: List[str] = field(default_factory=list)   # ran every sample, did not exit

    @property
    def span(self) -> float:
        """Wall seconds from the first plant's start to the last one's end."""
        if not self.plants:
            return float('nan')
        return max(p.done for p in self.plants) - min(p.started for p in self.plants)

    @property
    def cores_busy(self) -> float:
        """Mean number of cores the graph's processes kept busy during the loop."""
        return self.cpu_s / self.span if self.span > 0 else float('nan')

    @property
    def cpu_us_per_sample(self) -> float:
        """CPU microseconds per loop sample, all processes and plants together."""
        n = sum(p.samples for p in self.plants)
        return 1e6 * self.cpu_s / n if n else float('nan')

    @property
    def rate(self) -> float:
        """Aggregate loop samples/s: all plants' samples over the span."""
        if not self.plants:
            return float('nan')
        span = self.span
        return sum(p.samples for p in self.plants) / span if span > 0 else float('nan')


#: how K gyros' processes are laid out on the cores (loop_cpus): 'auto' splits one gyro
#: over two cores while the gyros are fewer than the cores and gives each gyro a core of its
#: own from there; 'split' and 'whole' force either
LAYOUTS = ('auto', 'split', 'whole')


def loop_cpus(gyro: int, ncpu: int, gyros: int = 1,
              layout: str = 'auto') -> Dict[str, Optional[int]]:
    """
    Cores of one gyro's processes, ``gyro`` of ``gyros``.

    Split: the loop pair (plant, force_balance, which never run at once) on
    one core, the add-on and the scenario on the other, so a gyro alone
    keeps the second core for its helpers.  Whole: all four on core
    ``gyro % ncpu``.  Once there are as many gyros as cores, a split layout
    puts processes of two gyros on every core, and a core that switches
    between different gyros' processes pays for it on every wake-up (case 6
    measures both layouts at K = ncpu, side by side); 'auto' keeps each
    gyro whole from there.
    """
    if layout not in LAYOUTS:
        raise ValueError(f'layout {layout!r}: one of {", ".join(LAYOUTS)}')
    if ncpu < 2:
        return {n: 0 for n in GRAPH_NODES}
    if layout == 'whole' or (layout == 'auto' and gyros >= ncpu):
        return {n: gyro % ncpu for n in GRAPH_NODES}
    a, b = gyro % 2, (gyro + 1) % 2
    return {'plant': a, 'force_balance': a, 'adaptive_addon': b, 'scenario': b}


def pin_env(box: Sandbox, cpu: Optional[int], base: Optional[Dict[str, str]] = None) -> dict:
    """
    Give the sandbox's environment, pinned to ``cpu`` by MEMS_GYRO_CPUS (None, -1: not).

    ``base``: the environment of another tree (a baseline's), default this process's.
    """
    pin = {'MEMS_GYRO_CPUS': str(cpu)} if cpu is not None and cpu >= 0 else {}
    return ros_env(box.domain_id, base=base, **pin)


def command_text(exe: str, args: Sequence[str], cpu: Optional[int]) -> str:
    """Write a node's command line as a user types it in the workspace."""
    pre = f'MEMS_GYRO_CPUS={cpu} ' if cpu is not None and cpu >= 0 else ''
    return (pre + 'scripts/ros2run mems_gyro_nodes ' + exe + ' '
            + ' '.join(shlex.quote(a) for a in args))


def start_gyros(graph: ProcessGroup, box: Sandbox, params: str, overrides: Dict, k: int,
                composed: bool, ncpu: int, namespaced: bool,
                base_env: Optional[Dict[str, str]] = None, layout: str = 'auto') -> List[str]:
    """Start K gyros (four processes or one each) laid out by ``layout``; their command lines."""
    commands = []
    for i in range(k):
        ns = f'/g{i}' if namespaced else None
        ov = dict(overrides)
        if i > 0:
            ov['publish_clock'] = False
        args = ros_args(params, ov, ns)
        shown = ros_args(display_path(params), ov, ns)
        tag = f'g{i}.' if ns else ''
        cpus = loop_cpus(i, ncpu, k, layout)
        for exe in (('gyro_composed',) if composed else GRAPH_NODES):
            cpu = cpus['plant' if composed else exe]
            graph.start_node(exe, args=args, env=pin_env(box, cpu, base_env), name=tag + exe)
            commands.append(command_text(exe, shown, cpu))
    return commands


def run_graph(params: str, duration_s: float, log_dir: str, k: int = 1, composed: bool = False,
              namespaced: bool = False, extra: Optional[Dict] = None,
              timeout_s: Optional[float] = None, ncpu: int = 2,
              base_env: Optional[Dict[str, str]] = None) -> GraphResult:
    """
    Run one graph case to its end in its own sandbox; its plants' runs and CPU time.

    ``base_env``: the environment of the tree whose nodes run (default this workspace's).
    """
    overrides = {'duration_s': float(duration_s), 'noise.enabled': True}
    overrides.update(extra or {})
    with sandbox() as box:
        graph = ProcessGroup(log_dir)
        try:
            cmds = start_gyros(graph, box, params, overrides, k, composed, ncpu, namespaced,
                               base_env)
            limit = timeout_s or (120.0 + 1.3e6 * duration_s * k / 300.0)
            series = sample_by_process(graph.processes, lambda: not graph.running(), limit)
            bad = {n: c for n, c in graph.poll().items() if c != 0}
            # a node that logged the end of its run ('done: N samples') but has not exited by
            # the limit hung in its teardown (end-of-run acknowledgements, DDS shutdown): its
            # loop figures are whole, so the case counts and the hang is reported, not hidden
            hung = [p.name for p in graph.processes
                    if p.name in bad and bad[p.name] is None and ' done: ' in p.log_text()]
            for name in hung:
                del bad[name]
                print(f'bench: {name} ran all its samples but had not exited {limit:.0f} s after '
                      'the start; stopped (its run counted)', file=sys.stderr)
            if bad:
                raise RuntimeError(
                    native_stacks.failure('graph processes', bad, graph) + '\n'
                    + graph.report())
            plants = plant_runs('\n'.join(p.log_text() for p in graph.processes))
            if len(plants) != k:
                raise RuntimeError(f'expected {k} plant "done" lines, found {len(plants)}')
            res = GraphResult(plants, [(p.name, p.pid) for p in graph.processes], cmds)
            res.hung_at_exit = hung
            per = cpu_by_process(series['cpu'], min(p.started for p in plants),
                                 max(p.done for p in plants))
            res.cpu_by_kind = by_kind(per)
            res.cpu_s = sum(res.cpu_by_kind.values()) if res.cpu_by_kind else float('nan')
            return res
        finally:
            graph.stop_all()
