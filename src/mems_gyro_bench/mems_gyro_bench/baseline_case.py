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
Case 8, before and after: this code beside a baseline revision's, in the same round.

Issue 12 restructured the code and asked that the graph and the kernel stay
within 5 % of the code before it, the plain engine within 15 %, measured
side by side.  Each round runs, for this tree and for the baseline
(:mod:`.baseline`), one after the other and in alternating order from round
to round: the four-process graph (R1, noise on, as case 2; both trees on
one Fast DDS set-up, :func:`graph_env`, best of ``GRAPH_RUNS_PER_TREE``), the compiled
kernel (``fast_engine.run``) and the plain reference engine
(``engine.run``), the engines in persistent worker processes
(:mod:`.engine_worker`: the same process setup for both, numba compiled
before timing, all pinned to core ``ENGINE_CPU``, ``WORKERS_PER_TREE`` of
them per tree, called in turn) whose calls alternate between the trees.  A
figure is the best of its calls in the round (the least disturbed one on a
shared machine); the ratios new / old divide two figures of the same round.
Beside the wall-time ratios, the same ratios in process CPU time, which
other processes taking the core away do not change.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from typing import Dict, IO, List, Optional, Sequence, Tuple

from mems_gyro_nodes.dds_profile import ENV as PROFILE_ENV, PROFILE_FILE, TRANSPORT_ENV

from .baseline import Tree
from .config import Sizes
from .graph_case import run_graph

#: figure key -> (comparison, target): issue 12's "no slower" bounds, new / old
TARGETS = {
    'baseline_graph/old': ('>=', 0.95),
    'baseline_graph_cpu/old': ('>=', 0.95),
    'baseline_fast/old': ('>=', 0.95),
    'baseline_fast_cpu/old': ('>=', 0.95),
    'baseline_plain/old': ('>=', 0.85),
    'baseline_plain_cpu/old': ('>=', 0.85),
}

#: (case, figure key, what it is) of the case's rows; ``{old}``: the baseline's label
ROWS = (
    ('8 before/after', 'baseline_graph_this', 'four-process graph, this code [samples/s]'),
    ('8 before/after', 'baseline_graph_old', 'four-process graph, {old} [samples/s]'),
    ('8 before/after', 'baseline_graph/old', 'graph: this / {old}'),
    ('8 before/after', 'baseline_graph_cpu/old',
     'graph: CPU per loop sample, {old} / this (> 1: this spends less)'),
    ('8 before/after', 'baseline_fast_this',
     'kernel fast_engine.run, R1 noise on, this code [samples/s]'),
    ('8 before/after', 'baseline_fast_old', 'kernel fast_engine.run, {old} [samples/s]'),
    ('8 before/after', 'baseline_fast/old', 'kernel: this / {old}'),
    ('8 before/after', 'baseline_fast_workers_this',
     'kernel, this code: fastest / slowest of its worker processes (best call of each)'),
    ('8 before/after', 'baseline_fast_workers_old',
     'kernel, {old}: fastest / slowest of its worker processes'),
    ('8 before/after', 'baseline_fast_cpu/old', 'kernel: this / {old}, in process CPU time'),
    ('8 before/after', 'baseline_plain_this',
     'plain engine.run, R1 noise on, this code [samples/s]'),
    ('8 before/after', 'baseline_plain_old', 'plain engine.run, {old} [samples/s]'),
    ('8 before/after', 'baseline_plain/old', 'plain engine: this / {old}'),
    ('8 before/after', 'baseline_plain_cpu/old',
     'plain engine: this / {old}, in process CPU time'),
)

#: how long a worker may take to start (numba compiles the old kernel on its first run)
READY_TIMEOUT_S = 1200.0
#: both trees' engine workers run on this core: a shared machine's cores can change speed
#: on their own (case 9's bare_after/before row shows it), and alternating calls on one core
#: see the same one
ENGINE_CPU = 0
#: engine worker processes per tree, called in turn: on this VM a fresh process runs the
#: compiled kernel at a speed of its own, steady for its life (the rows
#: baseline_fast_workers_* give fastest / slowest of a tree's workers in each run), so the
#: best of several processes, not of one, is the code's figure
WORKERS_PER_TREE = 3
#: graph runs per tree and round (four fresh processes each), the best counting
GRAPH_RUNS_PER_TREE = 3


class EngineWorker:
    """One :mod:`.engine_worker` process of a tree; requests and replies over its pipes."""

    def __init__(self, tree: Tree, log_dir: str, cpu: Optional[int] = None):
        self.tree = tree
        os.makedirs(log_dir, exist_ok=True)
        self.stderr_path = os.path.join(log_dir, f'engine_worker_{tree.label}.stderr')
        argv = [sys.executable, '-m', 'mems_gyro_bench.engine_worker', '--params', tree.params]
        if cpu is not None:
            argv += ['--cpu', str(cpu)]
        self._err: IO = open(self.stderr_path, 'wb')
        self.proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self._err, env=tree.env(), text=True, bufsize=1,
                                     start_new_session=True)
        self.ready = self._reply(READY_TIMEOUT_S)
        if not self.ready.get('ready'):
            raise RuntimeError(f'engine worker of {tree.label} did not start: {self.ready}')

    def _reply(self, timeout_s: float) -> Dict:
        import selectors
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        try:
            if not sel.select(timeout_s):
                raise TimeoutError(f'engine worker of {self.tree.label}: no answer in '
                                   f'{timeout_s:.0f} s; see {self.stderr_path}')
        finally:
            sel.close()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f'engine worker of {self.tree.label} exited '
                               f'(rc {self.proc.poll()}): {self._tail()}')
        return json.loads(line)

    def _tail(self) -> str:
        try:
            with open(self.stderr_path, errors='replace') as f:
                return f.read()[-3000:]
        except OSError:
            return ''

    def time(self, engine: str, duration_s: float) -> Dict[str, float]:
        """Time one ``run()`` of ``engine`` (fast or plain): samples, wall and CPU seconds."""
        self.proc.stdin.write(json.dumps({'engine': engine, 'duration_s': duration_s}) + '\n')
        self.proc.stdin.flush()
        reply = self._reply(600.0)
        if 'error' in reply:
            raise RuntimeError(f'engine worker of {self.tree.label}: {reply["error"]}')
        return reply

    def close(self) -> None:
        """End the worker (EOF on its stdin), killing it if it does not go."""
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(timeout=10)
        self._err.close()


def best_rates(runs: Sequence[Dict[str, float]]) -> Tuple[float, float]:
    """Give (samples per wall second, samples per CPU second) of the best of ``runs``."""
    wall = max(r['samples'] / r['wall_s'] for r in runs)
    cpu = max(r['samples'] / r['cpu_s'] for r in runs if r['cpu_s'] > 0) \
        if any(r['cpu_s'] > 0 for r in runs) else float('nan')
    return wall, cpu


def graph_env(key: str, tree: Tree) -> Dict[str, str]:
    """
    Environment of a tree's graph: both trees on the same Fast DDS set-up.

    The code before issue 14 ran its nodes on rmw_fastrtps's ``LOCALHOST``
    transports (shared memory and UDP) with Fast DDS's defaults; this one
    defaults to UDP loopback alone (RELIABILITY.md row 80), keeps shared
    memory behind ``MEMS_GYRO_DDS_TRANSPORT=shm``, and loads its lease and
    heartbeat profile (``fastdds_profile.xml``, :mod:`mems_gyro_nodes.dds_profile`):
    a reliable writer's heartbeat every 100 ms instead of 3 s, a set-up and
    not the code.  The before/after measures the code, so this tree runs on
    shared memory and the baseline with the same profile file.  Case 2
    measures this tree on its default transport.
    """
    env = tree.env()
    if key == 'this':
        env[TRANSPORT_ENV] = 'shm'
    else:
        env[PROFILE_ENV] = PROFILE_FILE
    return env


def round_order(r: int) -> Tuple[str, str]:
    """Which tree goes first in round ``r``: this one in even rounds, the baseline in odd."""
    return ('this', 'old') if r % 2 == 0 else ('old', 'this')


def graph_turns(order: Sequence[str], runs: Optional[int] = None) -> List[str]:
    """
    Give the order of the graph runs of a round: a b b a a b ..., ``runs`` per tree.

    Mirrored pairs, so that a drift of the machine over the round weighs on
    both trees alike.
    """
    runs = GRAPH_RUNS_PER_TREE if runs is None else runs
    pair = list(order) + list(order[::-1])
    return (pair * runs)[:len(order) * runs]


class BaselineBench:
    """This tree and a baseline, their engine workers started once for the whole run."""

    def __init__(self, this: Tree, old: Tree, sizes: Sizes, log_dir: str, ncpu: int = 2):
        self.trees = {'this': this, 'old': old}
        self.sizes = sizes
        self.ncpu = ncpu
        self.workers: Dict[str, List[EngineWorker]] = {}
        try:
            for key, tree in self.trees.items():
                self.workers[key] = []
                for i in range(WORKERS_PER_TREE):
                    self.workers[key].append(EngineWorker(tree, os.path.join(log_dir, str(i)),
                                                          cpu=ENGINE_CPU))
        except BaseException:
            self.close()
            raise

    def commands(self) -> List[str]:
        """List what the case runs, as commands relative to the workspace."""
        return [f'# the baseline {self.trees["old"].label}: git archive into '
                f'{self.trees["old"].shown_root}/tree, colcon build into its build/ and install/',
                '# its graph: the commands of case 2, with its install/local_setup.bash sourced '
                'instead of install/, and FASTDDS_DEFAULT_PROFILES_FILE set to the installed '
                "mems_gyro_nodes/fastdds_profile.xml; this tree's graph with "
                'MEMS_GYRO_DDS_TRANSPORT=shm',
                'python -m mems_gyro_bench.engine_worker --params config/r1_paper.yaml '
                f'--cpu {ENGINE_CPU}   '
                '# stdin: {"engine": "fast", "duration_s": '
                f'{self.sizes.baseline_fast_s}}} or {{"engine": "plain", ...}}']

    def _engines(self, v: Dict[str, float], order: Sequence[str]) -> None:
        s = self.sizes
        for engine, duration, calls in (('fast', s.baseline_fast_s, s.baseline_calls),
                                        ('plain', s.baseline_plain_s, s.baseline_calls)):
            runs: Dict[str, List[Dict[str, float]]] = {k: [] for k in order}
            by_worker: Dict[str, List[List[Dict[str, float]]]] = {
                k: [[] for _ in self.workers[k]] for k in order}
            for c in range(max(calls, WORKERS_PER_TREE)):
                for key in order:
                    i = c % len(self.workers[key])
                    by_worker[key][i].append(self.workers[key][i].time(engine, duration))
            for key in order:
                runs[key] = [r for w in by_worker[key] for r in w]
                v[f'baseline_{engine}_{key}'], v[f'baseline_{engine}_cpu_{key}'] = \
                    best_rates(runs[key])
                # how far apart the processes of one tree ran the same code
                bests = [best_rates(w)[0] for w in by_worker[key] if w]
                v[f'baseline_{engine}_workers_{key}'] = max(bests) / min(bests)
            v[f'baseline_{engine}/old'] = (v[f'baseline_{engine}_this']
                                           / v[f'baseline_{engine}_old'])
            v[f'baseline_{engine}_cpu/old'] = (v[f'baseline_{engine}_cpu_this']
                                               / v[f'baseline_{engine}_cpu_old'])

    def _graph(self, key: str, logs: str, name: str):
        tree = self.trees[key]
        return run_graph(tree.params, self.sizes.graph_duration_s, os.path.join(logs, name),
                         ncpu=self.ncpu, base_env=graph_env(key, tree))

    def _graphs(self, v: Dict[str, float], order: Sequence[str], logs: str) -> None:
        """
        Each tree's graph GRAPH_RUNS_PER_TREE times (:func:`graph_turns`), the best counting.

        Each run starts four processes, and each process draws a speed of its
        own (see WORKERS_PER_TREE): the best of several runs is the code's
        figure, as the best call is the engines'.
        """
        turns = graph_turns(order)
        best: Dict[str, object] = {}
        for i, key in enumerate(turns):
            g = self._graph(key, logs, f'baseline_graph_{key}_{i}')
            if key not in best or g.rate > best[key].rate:
                best[key] = g
        for key, g in best.items():
            v[f'baseline_graph_{key}'] = g.rate
            v[f'baseline_graph_cpu_us_{key}'] = g.cpu_us_per_sample
        v['baseline_graph/old'] = v['baseline_graph_this'] / v['baseline_graph_old']
        v['baseline_graph_cpu/old'] = (v['baseline_graph_cpu_us_old']
                                       / v['baseline_graph_cpu_us_this'])

    def measure(self, v: Dict[str, float], r: int, logs: str) -> None:
        """Round ``r``'s before/after figures into ``v``."""
        order = round_order(r)
        t0 = time.monotonic()
        self._engines(v, order)
        self._graphs(v, order, logs)
        v['baseline_case_s'] = time.monotonic() - t0

    def close(self) -> None:
        """End the workers."""
        for workers in self.workers.values():
            for w in workers:
                w.close()
        self.workers = {}


def findings(m: Dict[str, float], label: str) -> List[str]:
    """Say what each before/after ratio that misses its target shows (medians ``m``)."""
    notes = []
    for part, what in (('graph', 'four-process graph'), ('fast', 'kernel'),
                       ('plain', 'plain engine')):
        wall, cpu = m.get(f'baseline_{part}/old'), m.get(f'baseline_{part}_cpu/old')
        if wall is None:
            continue
        target = TARGETS[f'baseline_{part}/old'][1]
        if wall >= target and (cpu is None or cpu >= target):
            continue
        text = (f'Before/after, {what}: this / {label} = {wall:.3f} in wall time, '
                f'{cpu:.3f} in CPU time (target >= {target:g}). ')
        if cpu is not None and cpu < target:
            text += (f'This code spends {1.0 / cpu - 1.0:.0%} more CPU per sample than {label}: '
                     'a regression of the code, not of the machine.')
        else:
            text += 'In CPU time it holds: the wall figure is the other processes on the machine.'
        notes.append(text)
    return notes


def method(r) -> List[str]:
    """Write the Method section's paragraph on this case (``r``: the run's Results)."""
    b = r.extra.get('baseline')
    if 'baseline' not in r.cases or not b:
        return []
    s = r.sizes
    built = (f'built in this run in {b["build_s"]:.0f} s' if b.get('build_s')
             else "reused from an earlier run's build")
    return [
        f'- Before/after (case 8): `--baseline {b["rev"]}` (`make bench BASELINE={b["rev"]}`, '
        'or `make bench-full`): '
        f'commit {b["label"]} exported with `git archive` into `{b["root"]}/tree` and built with '
        f'the colcon of this venv into `{b["root"]}/build` and `install` ({built}); its processes '
        "run with this workspace's install replaced by that one on the same venv. Each round, in "
        'alternating order (this first in rounds 1 and 3): the four-process graph '
        f'({s.graph_duration_s:g} s simulated, as case 2) of each tree, {GRAPH_RUNS_PER_TREE} '
        f'runs per tree in the order {" ".join(graph_turns("ab"))}, the best counting, both '
        'trees on the same Fast DDS '
        "set-up: rmw_fastrtps's `LOCALHOST` transports (shared memory and UDP, the baseline's; "
        f'`{TRANSPORT_ENV}=shm` for this tree, whose default, measured in case 2, is UDP alone) '
        "and this tree's lease and heartbeat profile "
        f'(`{PROFILE_ENV}` set to the installed `mems_gyro_nodes/fastdds_profile.xml` for the '
        'baseline, which has none); the kernel '
        f'(`fast_engine.run`, {s.baseline_fast_s:g} s simulated) and the plain engine '
        f'(`engine.run`, {s.baseline_plain_s:g} s), {s.baseline_calls} calls each per tree, '
        f"alternating between the two trees' worker processes, {WORKERS_PER_TREE} per tree "
        f'called in turn (`python -m mems_gyro_bench.engine_worker --cpu {ENGINE_CPU}`: all on '
        'one core, and several processes because a process runs the compiled kernel at a speed '
        'of its own: the rows "fastest / slowest of its worker processes" show by how much), '
        'the best call counting, in wall time and in process CPU time.',
        '']
