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
BENCHMARKS.md: the table, what the numbers say, and the prose of the method.

Everything here is rendered from a :class:`~mems_gyro_bench.results.Results`
alone (``bench --render`` re-renders an earlier run without measuring);
commands and paths are given relative to the workspace.
"""

from __future__ import annotations

import os
import time
from typing import Dict, List, Sequence

from . import baseline_case, kernel_case, machine_speed, record_case, sensor_case
from .config import (ALL_CASES, display_path, FULL_ONLY_CASES, OPTIONAL_CASES,
                     PINGPONG_VARIANTS)
from .pingpong_case import pingpong_commands
from .results import Results, stamp
from .stats import fmt, spread
from .table import ALL_TARGETS, HEAD, TABLE_NOTE, table_rows


def _cpu_finding(m: Dict[str, float]) -> List[str]:
    g, pp, comp = (m.get(k) for k in ('graph_cpu_us_per_sample', 'pingpong_tuned_cpu_us',
                                      'composed_cpu_us_per_sample'))
    if not (g and pp and comp):
        return []
    return [
        f'Where a four-process sample goes: {g:.0f} us of CPU (all four processes) against '
        f'{pp:.0f} us per tuned ping-pong round trip. The composed graph runs the same node code, '
        f'publishes the same messages and hands them over in the process for {comp:.0f} us per '
        f'sample: so about {g - comp:.0f} us per sample is DDS delivery between processes (a '
        "write, the reader's listener thread, the executor's wake-up, the callback: two on the "
        'critical path, plus rate_input every 12 samples, /clock, u_C and the compensation once '
        f"per drive cycle) against the ping-pong's {pp:.0f} us for its two. The loop pair shares "
        f'one core and the graph keeps {m.get("graph_cores_busy", float("nan")):.2f} cores busy: '
        'this CPU time, not waiting, bounds the four-process figure.' + _pair_sentence(m)]


def _pair_sentence(m: Dict[str, float]) -> str:
    pair, work = m.get('graph_pair_cpu_us_per_sample'), m.get('graph_pair_cpu/pingpong_tuned_cpu')
    if not (pair and work):
        return ''
    held = m.get('graph/pingpong_tuned', float('nan'))
    return (f' The loop pair alone used {pair:.0f} us per loop sample on its core, {work:.2f} x '
            "the tuned ping-pong's CPU per round trip: with one loop sample per round trip, "
            f'both on one core, that bounds graph / tuned ping-pong near 1 / {work:.2f} = '
            f'{1 / work:.2f} (measured {held:.2f}).')


def _scale_finding(r: Results, m: Dict[str, float]) -> List[str]:
    ks = [k for k in r.sizes.scale_ks if f'scale_{k}' in m]
    if len(ks) < 2:
        return []
    nan = float('nan')
    agg = ' / '.join(f'x{m[f"scale_{k}/scale_1"]:.2f}' for k in ks)
    busy = ' / '.join(f'{m.get(f"scale_{k}_cores_busy", nan):.2f}' for k in ks)
    cpu = ' / '.join(f'{m.get(f"scale_{k}_cpu_us_per_sample", nan):.0f}' for k in ks)
    bend = None
    for a, b in zip(ks, ks[1:]):
        gain = m[f'scale_{b}/scale_1'] / m[f'scale_{a}/scale_1']   # medians of per-round ratios
        if gain < 0.75 * b / a:
            bend = (a, b, gain)
            break
    ideal = ' / '.join(f'x{k / ks[0]:g}' for k in ks)
    text = (f'Scale, K = {" / ".join(str(k) for k in ks)}: aggregate {agg} of K = 1 (ideal '
            f"{ideal}); the graph's processes keep {busy} of the {r.ncpu} cores busy and spend "
            f'{cpu} us of CPU per loop sample. ')
    cpu_max = m.get(f'scale_{ks[-1]}_cpu_us_per_sample', nan)
    if cpu_max == cpu_max and cpu_max > 0:
        text += (f'So the machine can give at most {r.ncpu} cores / {cpu_max:.0f} us = '
                 f'{fmt(r.ncpu * 1e6 / cpu_max)} samples/s to the graph, whatever K. ')
    sw = [(m.get(f'scale_{k}_switches_per_sample', nan),
           m.get(f'scale_{k}_cpu_us_per_switch', nan)) for k in ks]
    if all(a == a and b == b and a > 0 and b > 0 for a, b in sw):   # a short run: no samples
        text += ('Per loop sample the processes switch context ' + ' / '.join(
            f'{a:.1f}' for a, _ in sw) + ' times (every thread), at ' + ' / '.join(
            f'{b:.1f}' for _, b in sw) + ' us of CPU per switch')
        more, dearer = sw[-1][0] / sw[0][0], sw[-1][1] / sw[0][1]
        if dearer > 1.2 and dearer > more:
            text += (f': from K = {ks[0]} to {ks[-1]} a wake-up costs x{dearer:.2f} '
                     f'(switches per sample x{more:.2f}): the CPU grows per wake-up, not by '
                     'more wake-ups. ')
        elif more > 1.2:
            text += (f': from K = {ks[0]} to {ks[-1]} the switches per sample grow '
                     f'x{more:.2f} (the CPU per switch x{dearer:.2f}). ')
        else:
            text += '. '
    text += _layout_finding(r, m)
    if not bend:
        return [text + 'It does not bend within these K.']
    a, b, gain = bend
    busy_b = m.get(f'scale_{b}_cores_busy', nan)
    cpu_a = m.get(f'scale_{a}_cpu_us_per_sample', nan)
    cpu_b = m.get(f'scale_{b}_cpu_us_per_sample', nan)
    text += f'It bends between K = {a} and {b} (x{gain:.2f} for x{b / a:g} the gyros): '
    if busy_b >= 0.8 * r.ncpu:
        text += ('there the processes already use the cores: one lockstep gyro leaves them idle '
                 'while its messages are in flight, more gyros fill those gaps, and once the '
                 'cores are busy they only share them')
        text += (f'; the CPU time per sample also grows ({cpu_a:.0f} -> {cpu_b:.0f} us).'
                 if cpu_b > 1.1 * cpu_a else ' (the CPU time per sample stays about the same).')
    else:
        text += (f'the graph keeps only {busy_b:.2f} cores busy there: the rest of the machine is '
                 f'taken by other load (load average {r.extra.get("load_start")} .. '
                 f'{r.extra.get("load_end")}), so the bend is the share of the CPU the graph '
                 'gets.')
    return [text]


def _layout_finding(r: Results, m: Dict[str, float]) -> str:
    """Say what a core of its own per gyro gave at K = ncpu, against one gyro's split layout."""
    n, nan = r.ncpu, float('nan')
    ratio, dearer = m.get('scale_whole/split', nan), m.get('scale_split_cpu/whole_cpu', nan)
    if not (ratio == ratio and dearer == dearer):
        return ''
    return (f'At K = {n}, a core per gyro gives x{ratio:.2f} the aggregate of the split layout '
            f'(each gyro as one gyro runs: its loop pair on one core, its helpers on the other), '
            f'which spends x{dearer:.2f} the CPU per loop sample '
            f'({m.get("scale_split_cpu_us_per_sample", nan):.0f} against '
            f'{m.get(f"scale_{n}_cpu_us_per_sample", nan):.0f} us; '
            f'{m.get("scale_split_cpu_us_per_switch", nan):.1f} against '
            f'{m.get(f"scale_{n}_cpu_us_per_switch", nan):.1f} us per context switch): a core '
            "that switches between different gyros' processes pays for it on every wake-up; "
            'beyond K = the cores, two gyros share each core again. ')


def _memory_finding(r: Results) -> List[str]:
    mem = r.extra.get('memory')
    ps = [p for p in (mem or {}).get('processes', {}).values() if 'end_over_20' in p]
    if not ps:
        return []
    worst = max(abs(p['end_over_20'] - 1.0) for p in ps)
    slope = max(abs(p['slope_mib_per_100k']) for p in ps)
    return [f'Memory over {mem["samples"]:,} samples: every process ends within '
            f'{100 * worst:.1f} % of its RSS at 20 % of the run (largest slope over the second '
            f'half {slope:.3f} MiB per 100k samples): '
            + ('flat.' if worst < 0.05 and slope < 0.5 else 'NOT flat: see the table.')]


def findings(r: Results) -> List[str]:
    """Plain statements the numbers support: missed targets, CPU, the scale curve, memory."""
    s, m = r.summary(), r.medians()
    notes = []
    for key, (op, t) in ALL_TARGETS.items():
        if key in m and not (m[key] >= t if op == '>=' else m[key] <= t):
            notes.append(f'Missed: `{key}` = {fmt(m[key])} (target {op} {fmt(t)}, spread '
                         f'{spread(s[key])}).')
    load = '; '.join(r.extra.get('load_rounds', [])) or '?'
    old = r.extra.get('baseline', {}).get('label', 'the baseline')
    notes += (kernel_case.findings(m, r.ncpu, load) + sensor_case.findings(m, load)
              + record_case.findings(m) + baseline_case.findings(m, old))
    return (notes + _cpu_finding(m) + _scale_finding(r, m) + _memory_finding(r)
            + machine_speed.findings(r.rounds) + _retry_finding(r))


def _retry_finding(r: Results) -> List[str]:
    """Say which cases failed once and ran again (BenchRun._attempt), and how they failed."""
    retries = r.extra.get('retries', [])
    if not retries:
        return []
    runs = '; '.join(f'round {x["round"]}, {x["case"]}: {x["error"]}' for x in retries)
    return [f"Retried once (the figures are the second run's): {runs}. A failed run's logs "
            "stay in its round's log folder, the second run's in `retry/` below it; "
            "RELIABILITY.md's row 83 is the start-up fault known to do this."]


def _header(r: Results) -> List[str]:
    info, x = r.machine, r.extra
    argv = ''.join(' ' + (display_path(a) if os.path.isabs(a) else a) for a in r.argv)
    rendered = (f'; this report was rewritten from its results on {x["rendered"]} '
                '(`bench --render`, nothing re-measured).' if x.get('rendered') else '.')
    return [
        '# BENCHMARKS', '',
        f'Written by {_make_target(r.argv)} (`scripts/with_ws python -m mems_gyro_bench{argv}`): '
        'the run '
        f'ended {x.get("finished") or stamp(time.time())}, after {x.get("elapsed_s", 0):.0f} s'
        + rendered, '',
        '## Machine', '',
        f'- {info["nproc"]} cores (`nproc`; affinity {info["affinity"]}), {info["cpu_model"]}, '
        f'Linux {info["kernel"]}',
        f'- load average (/proc/loadavg: 1, 5, 15 min) {x.get("load_start")} at the start, '
        f'{x.get("load_end")} at the end; at the start of each round: '
        f'{"; ".join(x.get("load_rounds", [])) or "-"} (the machine is shared: other engineers '
        'run tests on it, and every wall-time figure is the share of the cores the bench got; '
        'the CPU-time figures beside them are not)',
        f'- Python {info["python"]}, rclpy {info.get("ros-rclpy")}, Fast DDS '
        f'{info.get("ros-fastdds")}, rmw_fastrtps_cpp {info.get("ros-rmw-fastrtps-cpp")}, numpy '
        f'{info.get("numpy")}, numba {info.get("numba")}; workspace `{info.get("git", "")}`',
        '']


def _make_target(argv: Sequence[str]) -> str:
    """Name the make target that runs the bench as ``argv`` says, or the command."""
    if '--cases' in argv or '--quick' in argv:
        return 'the command'
    return '`make bench-full`' if '--full' in argv else '`make bench`'


def _method(r: Results) -> List[str]:
    s = r.sizes
    left = [c for c in ALL_CASES if c not in r.cases]
    # what make bench-full adds to make bench: the long cases and the before/after
    full = [c for c in left if c in FULL_ONLY_CASES + OPTIONAL_CASES]
    return [
        '## Method', '',
        f'Cases run: {", ".join(r.cases)}'
        + (f'; left out of this run: {", ".join(left)} (their figures are absent'
           + ('; `make bench-full` runs ' + ', '.join(full) if full else '') + ').'
           if left else '.'), '',
        f'{s.repeats} rounds; each round runs every case once, in this order, so each ratio '
        'divides two figures measured minutes apart at most, in the same round; the table gives '
        'the median over the rounds and the min..max of the per-round values (of the ratio '
        'itself, not a ratio of medians).',
        '',
        "- Graph rates are the plant's: its loop samples over the wall time between its "
        '`started:` log line (its start gate opens; sample 0 is published next) and its `done:` '
        'line (after the last sample), from the ROS log stamps of the two lines. K gyros: all '
        "plants' samples over the span from the first start to the last end.",
        '- Each case runs in its own `ROS_DOMAIN_ID` (leased in 80..99), '
        '`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`, Fast DDS; the /dev/shm files it created are '
        'removed afterwards.'
        + (' A case that fails runs once more (the findings say which); a process that dies '
           "of a signal leaves a core, from which gdb writes every thread's native stack into "
           "the case's log folder (the error names the file), and the core is deleted."
           if r.extra.get('core_dumps') else
           ' A case that fails runs once more (the findings say which).'),
        '- Pinning (`MEMS_GYRO_CPUS` per process, read by the node runner, which pins every '
        "thread of the process, the DDS listener threads too): one gyro's loop pair (plant, "
        'force_balance) on one core, its adaptive_addon and scenario on the other; K gyros, as '
        f'many as the cores or more: all four processes of gyro i on core i % {r.ncpu} (case 6 '
        'runs K = the cores in both layouts). The tuned ping-pongs pin both processes to core 0, '
        'like the loop pair; the composed graph and the in-process ping-pong run on core 0.',
        "- Pumping: once started, the four-process graph's nodes run their events back to back "
        'inside the EventsExecutor (`spin_until_future_complete` until the next check or their '
        'end), and so do the tuned ping-pongs (`--spin batch`) they are held against; the '
        'composed graph and the in-process ping-pong run one event per `spin_once` call (the '
        'composed runner drains its in-process link after each), the default ping-pong too.',
        '- The graph is held against the tuned ping-pong run just before it and again just '
        'after it, on the same core (the mean of the two; the row "after / before" says how far '
        'the machine moved between them): a core of this shared VM changes speed over seconds.',
        "- The machine's own speed: before every case of a round, and after its last, the bench "
        'times one fixed pure-Python loop pinned to each core in turn (`machine_speed`, thread '
        'CPU time); the rows "- machine" give its fastest and slowest probe of the round, and '
        'a finding says when they differ by 15 % or more.',
        f'- Sizes: ping-pongs measured for {s.pingpong_s} s after {s.pingpong_warmup} round '
        f'trips; graph {s.graph_duration_s} s simulated '
        f'({int(s.graph_duration_s * 1214_000):,} samples), composed {s.composed_duration_s} s, '
        f'K gyros {s.scale_duration_s} s each; engine plain {s.engine_plain_s} s, compiled '
        f'{s.engine_fast_s} s; ensemble M = {s.ensemble_members}: compiled {s.ensemble_fast_s} s, '
        f'plain {s.ensemble_plain_s} s (designs built once beforehand: '
        f'{r.extra.get("ensemble_design_s", float("nan")):.1f} s, not timed).',
        ''] + sensor_case.method(r) + baseline_case.method(r) + [
        '### Commands', '',
        '```sh',
        'make bench      # = scripts/with_ws python -m mems_gyro_bench',
        '# 1: the ping-pongs (each pair in its own domain)']


def _commands(r: Results) -> List[str]:
    out = [pingpong_commands(name, r.sizes) for name in PINGPONG_VARIANTS]
    for case, cmds in r.commands.items():
        out.append(f'# {case}')
        out.extend(cmds)
    return out + ['```', '']


def _memory(r: Results) -> List[str]:
    mem = r.extra.get('memory')
    if not mem:
        return []
    shortened = ''
    if r.extra.get('memory_requested', 0) > mem['samples']:
        shortened = (f' Requested {r.extra["memory_requested"]:,} samples; shortened to fit the '
                     f"memory case's {r.sizes.memory_budget_s:g} s at the graph rate of this run "
                     '(3,000 samples/s when no graph case ran).')
    out = ['', '### 7. Memory', '',
           f'One four-process run of {mem["samples"]:,} samples ({mem["duration_s"]:.4g} s '
           f'simulated, {mem["wall_s"]:.1f} s wall, {fmt(mem["plant_rate"])} samples/s) with the '
           'recorder (`record --topic ...` of the four estimate topics and /clock, started '
           "first); every process's VmRSS sampled every 0.25 s; the columns are taken over the "
           "loop's span (the plant's start to its end: start-up imports excluded), the peak "
           'over the whole process.' + shortened,
           '',
           '| process | RSS at 20 % [MiB] | at 50 % | at end | peak (VmHWM) | end / 20 % | '
           'slope, 2nd half [MiB per 100k samples] |',
           '|---|---|---|---|---|---|---|']
    for name, p in mem['processes'].items():
        if 'rss_end_mib' in p:
            out.append(f'| {name} | {p["rss_20_mib"]:.1f} | {p["rss_50_mib"]:.1f} | '
                       f'{p["rss_end_mib"]:.1f} | {p["peak_mib"]:.1f} | {p["end_over_20"]:.3f} | '
                       f'{p["slope_mib_per_100k"]:+.3f} |')
    if mem.get('recorded'):
        out += ['', 'Recorded: ' + ', '.join(f'{t} {c}' for t, c in mem['recorded'].items())
                + ' messages.']
    return out


def _profiles(r: Results) -> List[str]:
    out: List[str] = []
    for key, title in (('profile_composed', 'composed graph'),
                       ('profile_engine', 'reference engine')):
        p = r.extra.get(key)
        if not p:
            continue
        out += ['', f'## Profile: {title}', '',
                f'`{p["command"]}`: {p["samples"]:,} samples, {p["total_s"]:.2f} s of profiled '
                f'time, {p["us_per_sample"]:.1f} us per sample (cProfile adds its own per-call '
                'overhead, so the shares matter more than the absolute figures).', '',
                '| where | s | us per sample |', '|---|---|---|']
        out += [f'| {c} | {t:.3f} | {u:.2f} |' for c, t, u in p['categories']]
        out += ['', '| top functions by own time | calls | own s | own us/sample | '
                'cum us/sample | category |', '|---|---|---|---|---|---|']
        out += [f'| `{name}` | {nc:,} | {tt:.3f} | {u:.2f} | {cu:.2f} | {c} |'
                for name, nc, tt, u, cu, c in p['top']]
    return out


def markdown(r: Results) -> str:
    """Render the whole of BENCHMARKS.md."""
    out = _header(r) + _method(r) + _commands(r)
    out += ['## Results', '', TABLE_NOTE, '',
            '| ' + ' | '.join(HEAD) + ' |', '|---' * len(HEAD) + '|']
    out += [f'| {" | ".join(row)} |' for row in table_rows(r)]
    out += _memory(r) + _profiles(r)
    notes = findings(r)
    if notes:
        out += ['', '## Reading the results', ''] + [f'- {n}' for n in notes]
    out += ['', '## Per-round values', '', '```']
    for i, v in enumerate(r.rounds):
        out.append(f'round {i + 1}: ' + ', '.join(f'{k}={fmt(x)}' for k, x in v.items()))
    out += ['```', '']
    return '\n'.join(out)
