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
Case 2 record: the four-process graph recorded whole by ``record``, beside it unrecorded.

The recorder runs as a process of its own (``record --topic NAME:TYPE`` of
every topic the graph publishes, as a user records a run), started first;
the graph waits for it (``wait_for_observers: 1``: a loop publisher starts
only once the recorder's subscription is matched, so the bag can be
complete). The rate is the plant's over its ``started:`` .. ``done:``
lines, as the unrecorded graph's (:mod:`.graph_case`), the CPU time of every
process, the recorder's apart, over the same span. Once the graph has
ended the recorder is stopped with SIGINT (it drains and closes the bag)
and its per-topic counts are checked against the run: every loop topic
must hold one message per loop sample, else the case fails.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
from typing import Dict, List, Optional, Tuple

from mems_gyro_core import topics
from mems_gyro_testing import ProcessGroup

from . import native_stacks
from .config import display_path, sandbox, TARGETS
from .graph_case import GraphResult, loop_cpus, plant_runs, run_graph, start_gyros
from .procfs import by_kind, sample_by_process
from .stats import cpu_over, fmt

#: Topics with one message per loop sample (the bag is complete when each holds them all).
PER_SAMPLE = tuple(topics.resolve(t) for t in (topics.POSITION, topics.CONTROL_FORCE))


def recorded_topics(namespace: str = '') -> List[str]:
    """Every topic the graph publishes, as ``record --topic`` takes them (NAME:TYPE)."""
    rows = topics.TOPICS + ((topics.CLOCK_RELATIVE,) if namespace.strip('/') else ())
    return [f'{topics.resolve(t.name, namespace)}:{t.msg_type}' for t in rows]


def _counts(text: str) -> Dict[str, int]:
    return {t: int(c) for t, c in re.findall(r'^(/\S+)\s+\S+\s+(\d+)\s*$', text, re.M)}


def pin_threads(pid: int, cpus) -> None:
    """Pin every thread of process ``pid`` (its DDS threads too) to ``cpus``."""
    for task in os.listdir(f'/proc/{pid}/task'):
        with contextlib.suppress(OSError):
            os.sched_setaffinity(int(task), cpus)


def recorder_cpu(ncpu: int) -> Optional[int]:
    """Give the core the recorder shares: the add-on's and the scenario's, not the loop pair's."""
    return loop_cpus(0, ncpu)['adaptive_addon'] if ncpu >= 2 else None


def run_recorded(params: str, duration_s: float, log_dir: str, ncpu: int = 2,
                 record_args: Tuple[str, ...] = (), pin: bool = True) -> Tuple[GraphResult, Dict]:
    """Run the graph with ``record`` of every topic; its result and the recorder's figures."""
    rec_cpu = recorder_cpu(ncpu) if pin else None
    bag = os.path.join(log_dir, 'bag')
    if os.path.exists(bag):
        shutil.rmtree(bag)
    os.makedirs(log_dir, exist_ok=True)
    overrides = {'duration_s': float(duration_s), 'noise.enabled': True,
                 'wait_for_observers': 1}
    with sandbox() as box:
        graph = ProcessGroup(log_dir)
        try:
            args = ['-o', bag, '-q', *record_args]
            args += [a for t in recorded_topics() for a in ('--topic', t)]
            rec = graph.start_node('record', package='mems_gyro_tools', args=args,
                                   env=box.env(), name='record')
            if not rec.wait_for_output(r'writing', timeout=60):
                raise RuntimeError('the recorder did not start\n' + graph.report())
            if rec_cpu is not None:
                pin_threads(rec.pid, {rec_cpu})
            cmds = start_gyros(graph, box, params, overrides, 1, False, ncpu, False)
            nodes = [p for p in graph.processes if p is not rec]
            limit = 120.0 + 1.3e6 * duration_s / 100.0
            series = sample_by_process(graph.processes,
                                       lambda: not any(p.is_running() for p in nodes), limit)
            bad = {p.name: p.returncode for p in nodes if p.returncode != 0}
            if bad:
                raise RuntimeError(
                    native_stacks.failure('recorded graph', bad, graph) + '\n'
                    + graph.report())
            rec.send_signal(signal.SIGINT)
            r = rec.wait(120)
            if r.returncode != 0:
                raise RuntimeError(f'the recorder exited {r.returncode}\n' + graph.report())
            text = rec.log_text()
        finally:
            graph.stop_all()
    plants = plant_runs('\n'.join(p.log_text() for p in nodes))
    if len(plants) != 1:
        raise RuntimeError(f'expected one plant "done" line, found {len(plants)}')
    p = plants[0]
    res = GraphResult(plants, [(q.name, q.pid) for q in graph.processes], cmds)
    per = {n: cpu_over(s, p.started, p.done) for n, s in series['cpu'].items()}
    res.cpu_s = sum(per.values())
    counts = _counts(text)
    short = {t: counts.get(t, 0) for t in PER_SAMPLE if counts.get(t, 0) != p.samples}
    if short:
        raise RuntimeError(f'bag incomplete: {short} of {p.samples} samples\n{text}')
    extra = {'recorder_cpu_s': per['record'], 'messages': sum(counts.values()),
             'counts': counts, 'cpu_s_by_process': per,
             'command': ('scripts/ros2run mems_gyro_tools record -o ' + display_path(bag) + ' '
                         + ' '.join(args[2:4]) + ' ...')}
    return res, extra


def measure(v: Dict[str, float], params: str, duration_s: float, logs: str, ncpu: int,
            say=print, pin: bool = True) -> List[str]:
    """Figures of the recorded graph into ``v`` (the unrecorded one too if the round lacks it)."""
    if 'graph' not in v:
        g = run_graph(params, duration_s, os.path.join(logs, 'graph_for_record'), ncpu=ncpu)
        v['graph'] = g.rate
        v['graph_cpu_us_per_sample'] = g.cpu_us_per_sample
    res, extra = run_recorded(params, duration_s, os.path.join(logs, 'record'), ncpu,
                              pin=pin)
    n = res.plants[0].samples
    v['recorded'] = res.rate
    v['recorded/graph'] = res.rate / v['graph']
    v['recorded_cpu_us_per_sample'] = res.cpu_us_per_sample
    v['recorder_cpu_us_per_sample'] = 1e6 * extra['recorder_cpu_s'] / n
    v['recorded_messages_per_sample'] = extra['messages'] / n
    # the loop pair's CPU while recorded, against the graph case's unrecorded pair (same round)
    pair = by_kind(extra['cpu_s_by_process'])
    if 'plant' in pair and 'force_balance' in pair:
        v['recorded_pair_cpu_us_per_sample'] = 1e6 * (pair['plant'] + pair['force_balance']) / n
    v['recorded_cores_busy'] = res.cores_busy
    say(f'  recorded graph: {fmt(res.rate)} samples/s = {v["recorded/graph"]:.2f} x unrecorded '
        f'({fmt(v["recorder_cpu_us_per_sample"])} us recorder CPU per sample)')
    return res.commands + [extra['command']]


#: a recorded rate below this share of its loop pair's CPU bound waited, besides computing
WAITED = 0.9


def findings(m: Dict[str, float]) -> List[str]:
    """Say what bounds the recorded rate when it misses: the loop pair's CPU or the recorder."""
    target = TARGETS['recorded/graph'][1]   # '>='
    ratio = m.get('recorded/graph')
    if ratio is None or ratio >= target:
        return []
    text = (f'Recording: {ratio:.3f} x the unrecorded rate. The recorder used '
            f'{m["recorder_cpu_us_per_sample"]:.0f} us of CPU per loop sample, on the core of the '
            "add-on and the scenario, not the loop pair's.")
    rec, bare = m.get('recorded_pair_cpu_us_per_sample'), m.get('graph_pair_cpu_us_per_sample')
    if rec and bare:
        more = rec - bare
        per_message = more / m['recorded_messages_per_sample']
        text += (f' The loop pair used {rec:.0f} us per loop sample recorded, against {bare:.0f} '
                 f'unrecorded (+{more:.0f} us, {per_message:.1f} us per recorded message). One '
                 "loop sample is one round trip on the pair's core, so that bounds recorded / "
                 f'unrecorded near {bare:.0f} / {rec:.0f} = {bare / rec:.2f}')
        busy = m.get('recorded_cores_busy')
        if ratio < WAITED * bare / rec and busy:
            text += (f', but it measured {ratio:.2f}, with the graph and the recorder keeping '
                     f"{busy:.2f} cores busy: the loop also waited, the pair's core idle while "
                     'the other one worked (the recorder, the add-on or the scenario), which no '
                     'CPU figure here counts.')
        elif bare / rec < target:
            text += (': what recording costs the loop is the work the writers do for a second '
                     'reader of each message (a second send, its acknowledgements), not the '
                     'recorder.')
        else:
            text += '.'
    return [text]
