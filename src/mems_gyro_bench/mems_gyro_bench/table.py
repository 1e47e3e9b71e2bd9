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
The results table: which figures, in which order, their targets and their share of the bound.

A row is shown when the run measured its figure; each gives the median over
the rounds, the min..max of the per-round values, the target and whether
the median meets it, and, for a kernel figure, the median of its per-round
fraction of the bound measured in the same round (:mod:`.kernel_case`).
"""

from __future__ import annotations

from typing import Dict, List, Tuple

from . import baseline_case, sensor_case
from .config import TARGETS
from .results import Results
from .stats import fmt, med, spread, verdict

#: every target of the report: the config's, then each case module's own
ALL_TARGETS = {**TARGETS, **sensor_case.TARGETS, **baseline_case.TARGETS}

Row = Tuple[str, str, str, str, str, str, str]

HEAD = ('case', 'figure', 'median', 'min..max', 'target', 'met', 'of bound')

TABLE_NOTE = (
    '"of bound": the figure as a fraction of the bound measured in the same round (case 0): '
    "ensemble figures of the throughput bound (the cores' share of it for one thread; "
    'threads over one thread of what the cores gave at once, all busy, on plain '
    "arithmetic), one gyro, the triad, fast_engine.run and gyro_sensor's loop samples of the "
    "latency bound of one gyro's loop-carried chain (three interleaved chains of the triad take "
    'no longer than one). "met": yes or NO against the target, for the median.')

#: figure key -> key of its per-round fraction of the bound
BOUND_OF: Dict[str, str] = {
    'single_ns': 'single_of_bound',
    'single/latency_bound': 'single_of_bound',
    'triad_ns': 'triad_of_bound',
    'triad/single': 'triad_of_bound',
    'engine_fast': 'engine_fast_of_bound',
    'ensemble_fast_gyro_samples_per_s': 'ensemble_fast/bound',
    'ensemble_fast_1thread': 'ensemble_fast_1thread/bound_1core',
    'ensemble_fast/1thread': 'ensemble_fast/1thread_of_bound',
    'ensemble_fast_end_to_end': 'ensemble_fast_end_to_end/bound',
    'baseline_fast_this': 'baseline_fast_this_of_bound',
    'baseline_fast_old': 'baseline_fast_old_of_bound',
    **sensor_case.BOUND_OF,
}

#: (case, figure key, what it is) of the rows, in order; ``{m}``, ``{n}``: members, cores
ROWS = (
    ('0 limit', 'limit_normal_ns_64_lanes',
     'one Gaussian draw as the kernel draws it (64 lanes) [ns]'),
    ('0 limit', 'limit_normal_ns_1_lanes', 'one Gaussian draw, one lane [ns]'),
    ('0 limit', 'limit_flops_per_gyro_sample',
     "the kernel's flops per gyro-sample (counted from its code)"),
    ('0 limit', 'limit_normals_per_gyro_sample', 'normals per gyro-sample'),
    ('0 limit', 'limit_vector_flops_per_ns',
     "vector FP rate of one core at the kernel's vector width [flops/ns]"),
    ('0 limit', 'limit_throughput_ns_per_gyro_sample_per_core',
     'throughput bound: one core per gyro-sample [ns]'),
    ('0 limit', 'limit_throughput_bound_gyro_samples_per_s',
     'throughput bound, {n} cores [gyro-samples/s]'),
    ('0 limit', 'limit_core_scaling',
     '{n} cores busy at once / one core, the same arithmetic on each (what threads can give)'),
    ('0 limit', 'limit_add_latency_ns', 'dependent add latency [ns]'),
    ('0 limit', 'limit_mul_latency_ns', 'dependent multiply latency [ns]'),
    ('0 limit', 'limit_chain_ops_per_sample',
     "one gyro's loop-carried chain [dependent operations per sample]"),
    ('0 limit', 'limit_chain_ns_per_sample', 'latency bound of one gyro [ns per sample]'),
    ('0 kernel', 'single_ns', 'one gyro, LoopStream (as gyro_sensor runs it) [ns per sample]'),
    ('0 kernel', 'single/latency_bound', 'one gyro / its latency bound'),
    ('0 kernel', 'single_cpu_ns', 'one gyro, thread CPU time [ns per sample]'),
    ('0 kernel', 'single_cpu/latency_bound', 'one gyro in thread CPU time / its latency bound'),
    ('0 kernel', 'triad_ns', 'triad (three members in one call) [ns per triad-sample]'),
    ('0 kernel', 'triad/single', 'triad / one gyro, time per sample'),
    ('0 kernel', 'triad_cpu/single_cpu', 'triad / one gyro, thread CPU time'),
    ('0 kernel', 'single_quiet_ns', 'one gyro without noise [ns per sample]'),
    ('0 kernel', 'single_quiet/latency_bound', 'one gyro without noise / its latency bound'),
    ('0 kernel', 'single_noise_ns', 'one gyro: what the noise adds to a sample [ns]'),
    ('0 kernel', 'single_draws_ns', "one gyro: its sample's normals at one lane's rate [ns]"),
    ('0 kernel', 'triad_quiet_ns', 'triad without noise [ns per triad-sample]'),
    ('0 kernel', 'triad_quiet/single_quiet', 'triad / one gyro, both without noise'),
    ('0 kernel', 'triad_noise_ns', 'triad: what the noise adds to a sample [ns]'),
    ('0 kernel', 'triad_draws_ns',
     "triad: its sample's normals at the rate of independent lanes (64) [ns]"),
    ('1 ceiling', 'pingpong_tuned',
     'ping-pong, EventsExecutor spun back to back + CDR bytes + core 0 [round trips/s]'),
    ('1 ceiling', 'pingpong_tuned_objects',
     'ping-pong, EventsExecutor spun back to back + message objects + core 0'),
    ('1 ceiling', 'pingpong_default', 'ping-pong, SingleThreadedExecutor, objects, unpinned'),
    ('1 ceiling', 'pingpong_tuned_cpu_us',
     'tuned ping-pong: CPU time per round trip, both sides [us]'),
    ('1 ceiling', 'pingpong_default_cpu_us', 'default ping-pong: CPU time per round trip [us]'),
    ('2 graph', 'graph', 'four-process graph, R1 noise on [samples/s]'),
    ('2 graph', 'graph/pingpong_tuned',
     'graph / tuned ping-pong (the mean of its runs just before and just after the graph)'),
    ('2 graph', 'pingpong_tuned_after/before',
     'tuned ping-pong just after the graph / just before it (how far the machine moved)'),
    ('2 graph', 'graph/pingpong_tuned_objects', 'graph / tuned ping-pong with message objects'),
    ('2 graph', 'graph/pingpong_default', 'graph / default ping-pong'),
    ('2 graph', 'graph_cores_busy', 'cores its four processes keep busy during the loop'),
    ('2 graph', 'graph_cpu_us_per_sample', 'CPU time per loop sample, all four processes [us]'),
    ('2 graph', 'graph_pair_cpu_us_per_sample',
     'CPU time per loop sample, the loop pair (plant, force_balance) on its core [us]'),
    ('2 graph', 'graph_pair_cpu/pingpong_tuned_cpu',
     "the loop pair's CPU per sample / the tuned ping-pong's per round trip (mean of both runs)"),
    ('2 record', 'recorded', 'four-process graph recording every topic [samples/s]'),
    ('2 record', 'recorded/graph', 'recorded / unrecorded graph, same round'),
    ('2 record', 'recorded_cpu_us_per_sample',
     'recorded: CPU time per loop sample, graph and recorder [us]'),
    ('2 record', 'recorder_cpu_us_per_sample', 'the recorder alone: CPU per loop sample [us]'),
    ('2 record', 'recorded_pair_cpu_us_per_sample',
     'recorded: CPU time per loop sample, the loop pair (plant, force_balance) on its core [us]'),
    ('2 record', 'recorded_cores_busy', 'recorded: cores kept busy (graph and recorder)'),
    ('2 record', 'recorded_messages_per_sample', 'messages recorded per loop sample'),
    ('3 composed', 'pingpong_inprocess', 'in-process ping-pong [round trips/s]'),
    ('3 composed', 'pingpong_inprocess_cpu_us',
     'in-process ping-pong: CPU time per round trip [us]'),
    ('3 composed', 'composed', 'gyro_composed [samples/s]'),
    ('3 composed', 'composed/pingpong_inprocess', 'composed / in-process ping-pong'),
    ('3 composed', 'composed_cpu_us_per_sample', 'CPU time per loop sample [us]'),
    ('3 composed', 'composed_dds',
     'gyro_composed, intra_process false: loop through DDS [samples/s]'),
    ('3 composed', 'composed_dds/pingpong_inprocess',
     'composed through DDS / in-process ping-pong'),
    ('3 composed', 'composed_dds_cpu_us_per_sample',
     'through DDS: CPU time per loop sample [us]'),
    ('4 engine', 'engine_plain', 'reference engine, plain Python [samples/s]'),
    ('4 engine', 'engine_fast', 'compiled kernel, fast_engine.run [samples/s]'),
    ('4 engine', 'engine_plain/graph', 'plain engine / four-process graph'),
    ('4 engine', 'engine_fast/graph', 'compiled engine / four-process graph'),
    ('4 engine', 'engine_fast/engine_plain', 'compiled / plain'),
    ('5 ensemble', 'ensemble_fast_gyro_samples_per_s',
     'M={m} compiled, {n} threads, stepping [gyro-samples/s]'),
    ('5 ensemble', 'ensemble_fast_1thread', 'M={m} compiled, one thread, stepping'),
    ('5 ensemble', 'ensemble_fast/1thread', '{n} threads / one thread'),
    ('5 ensemble', 'ensemble_fast_end_to_end',
     'M={m} compiled, {n} threads, with building the kernel arrays'),
    ('5 ensemble', 'ensemble_plain', 'M={m} plain step code on (M,) arrays [gyro-samples/s]'),
    ('5 ensemble', 'ensemble_fast/ensemble_plain', 'compiled / plain ensemble'),
    ('5 ensemble', 'ensemble_fast/engine_plain',
     'ensemble gyro-samples/s / plain single-gyro engine'),
    ('5 ensemble', 'ensemble_fast/engine_fast',
     'ensemble gyro-samples/s / compiled single-gyro engine'),
)

#: rows of case 6, one per K: (figure key pattern, what it is)
SCALE_ROWS = (
    ('scale_{k}', 'K={k} namespaced gyros, aggregate [samples/s]'),
    ('scale_{k}/scale_1', 'K={k} aggregate / K=1'),
    ('scale_{k}_per_gyro', 'K={k}, per gyro (median plant) [samples/s]'),
    ('scale_{k}_cores_busy', 'K={k}, cores the graph keeps busy (of {n})'),
    ('scale_{k}_cpu_us_per_sample', 'K={k}, CPU time per loop sample [us]'),
    ('scale_{k}_cpu/scale_1_cpu', 'K={k}, CPU per loop sample / K=1'),
    ('scale_{k}_switches_per_sample',
     'K={k}, context switches per loop sample (every thread of every process)'),
    ('scale_{k}_involuntary_per_sample', 'K={k}, of them involuntary (preempted)'),
    ('scale_{k}_cpu_us_per_switch', 'K={k}, CPU time per context switch [us]'),
)

#: rows after case 6 (gyro_sensor, the baseline)
LATER_ROWS = (
    ('6 scale', 'scale_4/scale_2', 'K=4 aggregate / K=2'),
    ('6 scale', 'scale_whole/split', 'K={n}: a core per gyro / split, aggregate'),
    ('6 scale', 'scale_split_cpu/whole_cpu',
     'K={n}: split / a core per gyro, CPU per loop sample'),
)

#: the machine's own speed over each round (machine_speed: a fixed loop before every case)
MACHINE_ROWS = (
    ('- machine', 'machine_ms_fastest',
     "a fixed workload's CPU time, its fastest probe of the round (one before every case) [ms]"),
    ('- machine', 'machine_ms_slowest', 'the same workload, its slowest probe of the round [ms]'),
    ('- machine', 'machine_spread', "slowest / fastest: how far the machine's speed moved"),
)

#: the rows the case modules define, after LATER_ROWS
CASE_ROWS = sensor_case.ROWS + baseline_case.ROWS + MACHINE_ROWS


def _row(s: Dict[str, List[float]], case: str, key: str, what: str) -> Row:
    t, ok = verdict(ALL_TARGETS, key, med(s[key]))
    frac = BOUND_OF.get(key)
    of_bound = f'{med(s[frac]):.2f}' if frac and frac in s else ''
    return (case, what, fmt(med(s[key])), spread(s[key]), t, ok, of_bound)


def table_rows(r: Results, extra_rows=()) -> List[Row]:
    """(case, figure, median, min..max, target, met, of bound) of every figure the run has."""
    s = r.summary()
    fill = {'m': r.sizes.ensemble_members, 'n': r.ncpu,
            'old': r.extra.get('baseline', {}).get('label', 'the baseline')}
    rows: List[Row] = []
    for case, key, what in ROWS:
        if key in s:
            rows.append(_row(s, case, key, what.format(**fill)))
    # K = ncpu's second run, split as one gyro runs (scale_split_*), after the K of each row
    ks = [(k, k) for k in r.sizes.scale_ks] + [('split', f'{r.ncpu} split')]
    for key, what in SCALE_ROWS:
        for k, shown in ks:
            if key.format(k=k) in s:
                rows.append(_row(s, '6 scale', key.format(k=k), what.format(k=shown, **fill)))
    for case, key, what in tuple(LATER_ROWS) + CASE_ROWS + tuple(extra_rows):
        if key in s:
            rows.append(_row(s, case, key, what.format(**fill)))
    return rows


def print_table(r: Results) -> str:
    """Render the table (and the memory run) as plain text for the terminal."""
    rows = table_rows(r)
    widths = [max(len(str(row[i])) for row in rows + [HEAD]) for i in range(len(HEAD))]
    lines = ['  '.join(str(c).ljust(w) for c, w in zip(HEAD, widths))]
    lines += ['  '.join(str(c).ljust(w) for c, w in zip(row, widths)) for row in rows]
    mem = r.extra.get('memory')
    if mem:
        lines.append('')
        lines.append(f'7 memory: {mem["samples"]:,} samples ({mem["duration_s"]:.3g} s simulated) '
                     f'in {mem["wall_s"]:.1f} s wall')
        for name, p in mem['processes'].items():
            if 'rss_end_mib' in p:
                lines.append(f'  {name:<16} peak {p["peak_mib"]:7.1f} MiB   RSS end/20% '
                             f'{p["end_over_20"]:.3f}   slope {p["slope_mib_per_100k"]:+.2f} MiB '
                             'per 100k samples')
    return '\n'.join(lines)
