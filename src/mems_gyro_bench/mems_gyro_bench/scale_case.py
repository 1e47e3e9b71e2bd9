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
Case 6, scale: K = 1, 2, 4 namespaced four-process gyros, and where their CPU time goes.

Each K runs its gyros under ``/g0`` .. ``/g{K-1}`` (:func:`.graph_case.start_gyros`)
to their ends. Beside the aggregate rate (all plants' samples over the span
from the first start to the last end), the CPU time of every process is
sampled over that span and summed per node kind (plant, force_balance,
adaptive_addon, scenario): CPU per loop sample of each kind, at each K, is
what shows a cost that grows with the number of gyros (the figure that is
fair on 2 cores, where K = 4 is 16 processes).
"""

from __future__ import annotations

import os
from typing import Dict, List, Sequence, Tuple

from mems_gyro_testing import GRAPH_NODES, ProcessGroup

from . import native_stacks
from .config import sandbox
from .graph_case import GraphResult, plant_runs, start_gyros
from .procfs import by_kind, cpu_by_process, sample_by_process
from .stats import fmt


def run_scaled(params: str, duration_s: float, log_dir: str, k: int, ncpu: int = 2,
               layout: str = 'auto') -> Tuple[GraphResult, Dict[str, float], Dict[str, float]]:
    """
    Run K namespaced gyros to their ends, laid out on the cores by ``layout`` (loop_cpus).

    Returns the result, CPU seconds per node kind, and the context switches
    of all the processes over the loop's span ({'voluntary': n, 'involuntary': n}).
    """
    overrides = {'duration_s': float(duration_s), 'noise.enabled': True}
    with sandbox() as box:
        graph = ProcessGroup(log_dir)
        try:
            cmds = start_gyros(graph, box, params, overrides, k, False, ncpu, True,
                               layout=layout)
            limit = 120.0 + 1.3e6 * duration_s * k / 300.0
            series = sample_by_process(graph.processes, lambda: not graph.running(), limit)
            bad = {n: c for n, c in graph.poll().items() if c != 0}
            if bad:
                raise RuntimeError(
                    native_stacks.failure('graph processes', bad, graph) + '\n'
                    + graph.report())
            plants = plant_runs('\n'.join(p.log_text() for p in graph.processes))
            if len(plants) != k:
                raise RuntimeError(f'expected {k} plant "done" lines, found {len(plants)}')
        finally:
            graph.stop_all()
    res = GraphResult(plants, [(p.name, p.pid) for p in graph.processes], cmds)
    t0, t1 = min(p.started for p in plants), max(p.done for p in plants)
    per = cpu_by_process(series['cpu'], t0, t1)
    res.cpu_s = sum(c for c in per.values() if c == c)
    switches = {key: sum(c for c in cpu_by_process(series[key], t0, t1).values() if c == c)
                for key in ('voluntary', 'involuntary')}
    return res, by_kind(per), switches


def run_one(v: Dict[str, float], key: str, params: str, duration_s: float, log_dir: str, k: int,
            ncpu: int, commands: Dict[str, List[str]], layout: str) -> None:
    """One run of K gyros: its figures into ``v`` under ``key`` (``scale_2``, ``scale_split``)."""
    from .stats import med
    g, kinds, switches = run_scaled(params, duration_s, log_dir, k, ncpu, layout)
    commands.setdefault(f'scale{k}' + (f' {layout}' if layout != 'auto' else ''), g.commands)
    n = sum(p.samples for p in g.plants)
    v[key] = g.rate
    v[f'{key}_per_gyro'] = med([p.rate for p in g.plants])
    v[f'{key}_cores_busy'] = g.cores_busy
    v[f'{key}_cpu_us_per_sample'] = g.cpu_us_per_sample
    for kind, c in kinds.items():
        v[f'{key}_{kind}_cpu_us_per_sample'] = 1e6 * c / n
    total = switches['voluntary'] + switches['involuntary']
    v[f'{key}_switches_per_sample'] = total / n
    v[f'{key}_involuntary_per_sample'] = switches['involuntary'] / n
    v[f'{key}_cpu_us_per_switch'] = 1e6 * g.cpu_s / total if total > 0 else float('nan')


def measure(v: Dict[str, float], params: str, duration_s: float, ks: Sequence[int], logs: str,
            ncpu: int, commands: Dict[str, List[str]], say=print) -> None:
    """
    Figures of case 6 into ``v``: aggregate, per gyro, CPU per sample, per node kind.

    K = ncpu runs twice: laid out as every K is ('auto': a core per gyro
    from there), and split as one gyro runs (``scale_split_*``): the pair
    of figures is what the layout is chosen on.
    """
    for k in ks:
        run_one(v, f'scale_{k}', params, duration_s, os.path.join(logs, f'scale{k}'), k, ncpu,
                commands, 'auto')
    if ncpu >= 2 and ncpu in ks:
        run_one(v, 'scale_split', params, duration_s, os.path.join(logs, 'scale_split'), ncpu,
                ncpu, commands, 'split')
        v['scale_whole/split'] = v[f'scale_{ncpu}'] / v['scale_split']
        v['scale_split_cpu/whole_cpu'] = (v['scale_split_cpu_us_per_sample']
                                          / v[f'scale_{ncpu}_cpu_us_per_sample'])
    k1 = ks[0]
    for k in ks:
        v[f'scale_{k}/scale_{k1}'] = v[f'scale_{k}'] / v[f'scale_{k1}']
        cpu, cpu1 = v[f'scale_{k}_cpu_us_per_sample'], v[f'scale_{k1}_cpu_us_per_sample']
        # a run shorter than two CPU samples has no CPU figure (0): no ratio then
        v[f'scale_{k}_cpu/scale_{k1}_cpu'] = cpu / cpu1 if cpu1 > 0 else float('nan')
    if 2 in ks and 4 in ks:
        v['scale_4/scale_2'] = v['scale_4'] / v['scale_2']
    say('  scale: ' + ', '.join(
        f'K={k}: {fmt(v[f"scale_{k}"])} ({fmt(v[f"scale_{k}_cpu_us_per_sample"])} us CPU/sample: '
        + ' '.join(f'{kind} {fmt(v.get(f"scale_{k}_{kind}_cpu_us_per_sample", float("nan")))}'
                   for kind in GRAPH_NODES) + ')' for k in ks))
