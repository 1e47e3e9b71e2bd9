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
One bench run: rounds of every case, side by side, then the profiles and the memory run.

Every figure is a ratio of two things measured in the same round of the same
run (the machine is shared and noisy: absolute numbers drift, ratios much
less), each round repeated; the report gives the median and the min..max
over the rounds.
"""

from __future__ import annotations

import os
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from . import machine_speed, native_stacks, record_case, scale_case
from .baseline import Tree
from .baseline_case import BaselineBench
from .config import Sizes
from .engine_case import EngineBench, EnsembleBench
from .graph_case import run_graph
from .kernel_case import KernelBench
from .memory_case import run_memory
from .pingpong_case import run_pingpong
from .procfs import loadavg, machine_info, usable_cpus
from .profile_case import profile_composed, profile_engine
from .results import Results, stamp
from .sensor_case import SensorBench
from .stats import fmt, med


def memory_run_samples(sizes: Sizes, graph_rates: List[float]) -> Tuple[int, float]:
    """
    Return the memory run's samples and graph rate: all it asks, unless they overrun its time.

    The rate is the median of the run's graph rounds; without a graph case
    a guess of 3,000 samples/s.  The run is shortened only on a machine
    whose graph cannot do ``memory_samples`` within ``memory_budget_s``
    (with a tenth to spare for the recorder beside it).
    """
    rate = med(graph_rates) if graph_rates else float('nan')
    if not rate == rate or rate <= 0:
        rate = 3000.0
    return int(min(sizes.memory_samples, max(2000, 0.9 * rate * sizes.memory_budget_s))), rate


def hold_against_bracket(v: Dict[str, float], after: float) -> None:
    """
    Hold the graph against the tuned ping-pong run just before it and just after it.

    A core of a shared VM changes speed over seconds, so a ping-pong timed
    only before the graph, with other cases between, moved the round's
    ratio more than the graph itself moved.  The mean of the two
    bracketing runs moves with the machine as the graph does, and their
    ratio says how much it moved.
    """
    before = v['pingpong_tuned']
    v['pingpong_tuned_after'] = after
    v['pingpong_tuned_after/before'] = after / before
    v['graph/pingpong_tuned'] = v['graph'] / (0.5 * (before + after))


class BenchRun:
    """Measures the cases of one run into a :class:`Results`."""

    def __init__(self, params: str, shown_params: str, sizes: Sizes, log_dir: str,
                 cases: Sequence[str], argv: Sequence[str],
                 say: Callable[[str], None] = print, baseline: Optional[Tree] = None):
        self.params = params
        self.baseline = baseline
        self.log_dir = log_dir
        self.cases = set(cases)
        self.say = say
        self.t_start = time.monotonic()
        self.results = Results(sizes, list(cases), shown_params, list(argv), machine_info(),
                               usable_cpus())

    @property
    def sizes(self) -> Sizes:
        """Sizes of this run."""
        return self.results.sizes

    def _pingpongs(self, v: Dict[str, float], logs: str) -> None:
        # the tuned one last: the graph that follows is held against it (and its re-run after)
        for name in ('default', 'tuned_objects', 'tuned'):
            v[f'pingpong_{name}'], v[f'pingpong_{name}_cpu_us'] = run_pingpong(
                name, self.sizes, logs)
            self.say(f'  ping-pong {name}: {fmt(v[f"pingpong_{name}"])} round trips/s, '
                     f'{fmt(v[f"pingpong_{name}_cpu_us"])} us CPU each')

    def _graph(self, v: Dict[str, float], logs: str) -> None:
        ncpu = self.results.ncpu
        g = run_graph(self.params, self.sizes.graph_duration_s, os.path.join(logs, 'graph'),
                      ncpu=ncpu)
        self.results.commands.setdefault('graph', g.commands)
        v['graph'] = g.rate
        v['graph_reported'] = g.plants[0].samples / g.plants[0].wall_reported
        v['graph_cores_busy'] = g.cores_busy
        v['graph_cpu_us_per_sample'] = g.cpu_us_per_sample
        self.say(f'  four-process graph: {fmt(v["graph"])} samples/s')
        for name in ('tuned_objects', 'default'):
            v[f'graph/pingpong_{name}'] = v['graph'] / v[f'pingpong_{name}']
        after, after_cpu_us = run_pingpong('tuned', self.sizes, os.path.join(logs, 'after_graph'))
        hold_against_bracket(v, after)
        # the loop pair's work per loop sample against the ping-pong's per round trip, on the
        # same core: how much more than one round trip a loop sample asks of that core
        pair = [g.cpu_by_kind.get(kind) for kind in ('plant', 'force_balance')]
        if None not in pair:
            n = g.plants[0].samples
            v['graph_pair_cpu_us_per_sample'] = 1e6 * sum(pair) / n
            v['graph_pair_cpu/pingpong_tuned_cpu'] = v['graph_pair_cpu_us_per_sample'] / (
                0.5 * (v['pingpong_tuned_cpu_us'] + after_cpu_us))
        self.say(f'  ping-pong tuned after the graph: {fmt(after)} round trips/s')

    def _composed(self, v: Dict[str, float], logs: str) -> None:
        s, ncpu = self.sizes, self.results.ncpu
        v['pingpong_inprocess'], v['pingpong_inprocess_cpu_us'] = run_pingpong(
            'inprocess', s, logs)
        c = run_graph(self.params, s.composed_duration_s, os.path.join(logs, 'composed'),
                      composed=True, ncpu=ncpu)
        self.results.commands.setdefault('composed', c.commands)
        v['composed'] = c.rate
        v['composed_cores_busy'] = c.cores_busy
        v['composed_cpu_us_per_sample'] = c.cpu_us_per_sample
        v['composed/pingpong_inprocess'] = v['composed'] / v['pingpong_inprocess']
        # the same process with every loop message through DDS (intra_process: false)
        c = run_graph(self.params, s.composed_duration_s / 2, os.path.join(logs, 'composed_dds'),
                      composed=True, ncpu=ncpu, extra={'intra_process': False})
        self.results.commands.setdefault('composed_dds', c.commands)
        v['composed_dds'] = c.rate
        v['composed_dds_cpu_us_per_sample'] = c.cpu_us_per_sample
        v['composed_dds/pingpong_inprocess'] = v['composed_dds'] / v['pingpong_inprocess']
        self.say(f'  in-process ping-pong {fmt(v["pingpong_inprocess"])}, composed graph '
                 f'{fmt(v["composed"])} (through DDS: {fmt(v["composed_dds"])})')

    def _engine(self, v: Dict[str, float], eng: EngineBench) -> None:
        v['engine_plain'] = eng.plain()
        v['engine_fast'] = eng.fast()
        v['engine_fast/engine_plain'] = v['engine_fast'] / v['engine_plain']
        if 'limit_chain_ns_per_sample' in v:
            v['engine_fast_of_bound'] = (v['engine_fast']
                                         / v['limit_latency_bound_samples_per_s'])
        if 'graph' in v:
            v['engine_plain/graph'] = v['engine_plain'] / v['graph']
            v['engine_fast/graph'] = v['engine_fast'] / v['graph']
        self.say(f'  engine plain {fmt(v["engine_plain"])}, compiled {fmt(v["engine_fast"])} '
                 'samples/s')

    def _ensemble(self, v: Dict[str, float], ens: EnsembleBench) -> None:
        fast, v['ensemble_fast_end_to_end'] = ens.fast()
        v['ensemble_fast_gyro_samples_per_s'] = fast
        one, v['ensemble_fast_1thread_end_to_end'] = ens.fast(threads=1)
        v['ensemble_fast_1thread'] = one
        v['ensemble_plain'] = ens.plain()
        v['ensemble_fast/ensemble_plain'] = fast / v['ensemble_plain']
        v['ensemble_fast/1thread'] = fast / one
        # of what the cores give at once, measured in this round (case 0), else of the core count
        cores = v.get('limit_core_scaling', self.results.ncpu)
        v['ensemble_fast/1thread_of_bound'] = fast / one / cores
        bound = v.get('limit_throughput_bound_gyro_samples_per_s')
        if bound:
            v['ensemble_fast/bound'] = fast / bound
            v['ensemble_fast_1thread/bound_1core'] = one / (bound / self.results.ncpu)
            v['ensemble_fast_end_to_end/bound'] = v['ensemble_fast_end_to_end'] / bound
        if 'engine_plain' in v:
            v['ensemble_fast/engine_plain'] = fast / v['engine_plain']
            v['ensemble_fast/engine_fast'] = fast / v['engine_fast']
        self.say(f'  ensemble M={self.sizes.ensemble_members}: compiled {fmt(fast)} '
                 f'gyro-samples/s ({fmt(one)} on one thread), plain {fmt(v["ensemble_plain"])}')

    def _kernel(self, v: Dict[str, float], kb: KernelBench) -> None:
        kb.measure(v)
        self.say(f'  kernel: bound {fmt(v["limit_throughput_bound_gyro_samples_per_s"])} '
                 f'gyro-samples/s on {self.results.ncpu} cores (normal '
                 f'{v["limit_normal_ns_64_lanes"]:.2f} ns, '
                 f'{v["limit_flops_per_gyro_sample"]:.0f} flops); one gyro '
                 f'{v["single_ns"]:.1f} ns/sample = {v["single/latency_bound"]:.2f} x its latency '
                 f'bound; triad {v["triad/single"]:.2f} x one gyro')

    def _scale(self, v: Dict[str, float], logs: str) -> None:
        s = self.sizes
        scale_case.measure(v, self.params, s.scale_duration_s, s.scale_ks, logs,
                           self.results.ncpu, self.results.commands, say=self.say)

    def _record(self, v: Dict[str, float], logs: str) -> None:
        cmds = record_case.measure(v, self.params, self.sizes.graph_duration_s, logs,
                                   self.results.ncpu, say=self.say)
        self.results.commands.setdefault('record', cmds)

    def _sensor(self, v: Dict[str, float], sb: SensorBench, logs: str,
                kb: Optional[KernelBench] = None) -> None:
        sb.measure(v, logs, bare_on_core=kb.stream_ns_on if kb is not None else None)
        for case, cmds in sb.commands.items():
            self.results.commands.setdefault(case, cmds)
        self.say('  gyro_sensor real-time factor: ' + ', '.join(
            f'{k[len("sensor_"):-len("_rtf")]} {v[k]:.3g}' for k in v
            if k.startswith('sensor_') and k.endswith('_rtf') and '_cpu_' not in k))

    def _baseline(self, v: Dict[str, float], bb: BaselineBench, r: int, logs: str) -> None:
        bb.measure(v, r, logs)
        self.results.commands.setdefault(f'baseline {bb.trees["old"].label}', bb.commands())
        if 'limit_latency_bound_samples_per_s' in v:
            for tree in ('this', 'old'):
                v[f'baseline_fast_{tree}_of_bound'] = (v[f'baseline_fast_{tree}']
                                                       / v['limit_latency_bound_samples_per_s'])
        self.say(f'  before/after (this / {bb.trees["old"].label}): graph '
                 f'{v["baseline_graph/old"]:.3f}, kernel {v["baseline_fast/old"]:.3f}, plain '
                 f'{v["baseline_plain/old"]:.3f}')

    def _attempt(self, r: int, case: str, logs: str, run: Callable[[str], None]) -> None:
        """
        Run a case that starts processes; if it fails, run it once more and keep the failure.

        One process start in many can die of a fault outside this code (RELIABILITY.md
        row 83: a segfault in a Fast DDS thread while a participant starts), and a bench run
        that stopped there lost every round before it.  A second failure is no such chance and
        stops the run; the first is kept in ``extra['retries']``, and the report says so.
        The retry logs to ``retry/`` in the round's log folder, where the failed run's logs
        stay for reading.
        """
        try:
            run(logs)
        except RuntimeError as e:
            first = (str(e).splitlines() or [type(e).__name__])[0][:300]
            self.results.extra.setdefault('retries', []).append(
                {'round': r + 1, 'case': case, 'error': first})
            self.say(f'  {case} failed ({first}); running it once more')
            run(os.path.join(logs, 'retry'))

    def run_round(self, r: int, eng: Optional[EngineBench], ens: Optional[EnsembleBench],
                  kb: Optional[KernelBench] = None, sb: Optional[SensorBench] = None,
                  bb: Optional[BaselineBench] = None) -> Dict[str, float]:
        """Run every case once, each after a probe of the machine's speed; the round's figures."""
        v: Dict[str, float] = {}
        logs = os.path.join(self.log_dir, f'round{r}')
        cpus = sorted(os.sched_getaffinity(0))
        steps: List[Tuple[str, Callable[[], None]]] = []
        if kb is not None:
            steps.append(('kernel', lambda: self._kernel(v, kb)))
        if sb is not None:
            steps.append(('sensor', lambda: self._attempt(
                r, 'sensor', logs, lambda d: self._sensor(v, sb, d, kb))))
        for case, run in (('pingpong', self._pingpongs), ('graph', self._graph),
                          ('record', self._record), ('composed', self._composed)):
            if case in self.cases or (case == 'pingpong' and 'graph' in self.cases):
                steps.append((case, lambda case=case, run=run: self._attempt(
                    r, case, logs, lambda d: run(v, d))))
        if eng is not None:
            steps.append(('engine', lambda: self._engine(v, eng)))
        if ens is not None:
            steps.append(('ensemble', lambda: self._ensemble(v, ens)))
        if 'scale' in self.cases:
            steps.append(('scale', lambda: self._attempt(
                r, 'scale', logs, lambda d: self._scale(v, d))))
        if bb is not None:
            steps.append(('baseline', lambda: self._baseline(v, bb, r, logs)))
        for case, step in steps + [('end', lambda: None)]:
            v[f'machine_ms_before_{case}'] = machine_speed.probe(cpus)
            step()
        machine_speed.round_figures(v, [case for case, _ in steps] + ['end'])
        return v

    def _memory(self) -> None:
        s, extra = self.sizes, self.results.extra
        samples, rate = memory_run_samples(s, [v['graph'] for v in self.results.rounds
                                               if 'graph' in v])
        extra['memory_requested'] = s.memory_samples
        self.say(f'memory: a {samples:,}-sample four-process run with a recorder '
                 f'(about {samples / rate:.0f} s at {fmt(rate)} samples/s)')
        extra['memory'] = run_memory(self.params, samples, os.path.join(self.log_dir, 'memory'),
                                     self.results.ncpu)

    def _baseline_bench(self) -> Optional[BaselineBench]:
        if 'baseline' not in self.cases or self.baseline is None:
            return None
        old = self.baseline
        self.results.extra['baseline'] = {'rev': old.rev, 'label': old.label,
                                          'root': old.shown_root, 'build_s': old.build_s}
        self.say(f'starting the engine workers of this tree and of {old.label} ...')
        this = Tree(label='this', params=self.params)
        bb = BaselineBench(this, old, self.sizes, os.path.join(self.log_dir, 'baseline'),
                           self.results.ncpu)
        # where each worker's mems_gyro_core came from (in results.json, not in the report)
        self.results.extra['baseline']['cores'] = {k: sorted({w.ready.get('core') for w in ws})
                                                   for k, ws in bb.workers.items()}
        return bb

    def run(self) -> Results:
        """Every round, then the profiles and the memory run; the results."""
        s, extra = self.sizes, self.results.extra
        extra['load_start'] = loadavg()
        # a process that dies of a signal leaves a core, read into its case's native stacks
        extra['core_dumps'] = native_stacks.allow_core_dumps()
        wants_engine = 'engine' in self.cases or 'ensemble' in self.cases
        eng = EngineBench(self.params, s) if wants_engine else None
        ens = None
        if 'ensemble' in self.cases:
            self.say(f'building {s.ensemble_members} ensemble designs ...')
            ens = EnsembleBench(eng.cfg, s)
            extra['ensemble_design_s'] = ens.design_s
        eng_round = eng if 'engine' in self.cases else None
        kb = KernelBench(self.params, s, self.results.ncpu) if 'kernel' in self.cases else None
        sb = None
        if 'sensor' in self.cases:
            sb = SensorBench(self.params, {1: s.sensor_single_s, 3: s.sensor_triad_s},
                             self.results.ncpu)
        bb = self._baseline_bench()
        try:
            for r in range(s.repeats):
                extra.setdefault('load_rounds', []).append(loadavg())
                self.say(f'round {r + 1}/{s.repeats} (load {extra["load_rounds"][-1]})')
                self.results.rounds.append(self.run_round(r, eng_round, ens, kb, sb, bb))
        finally:
            if bb is not None:
                bb.close()
        if 'profile' in self.cases:
            self.say('profiling the composed graph and the engine ...')
            extra['profile_composed'] = profile_composed(self.params, s.profile_duration_s,
                                                         os.path.join(self.log_dir, 'profile'))
            extra['profile_engine'] = profile_engine(self.params, s.profile_engine_s)
        if 'memory' in self.cases:
            self._memory()
        extra['load_end'] = loadavg()
        extra['elapsed_s'] = time.monotonic() - self.t_start
        extra['finished'] = stamp(time.time())
        return self.results
