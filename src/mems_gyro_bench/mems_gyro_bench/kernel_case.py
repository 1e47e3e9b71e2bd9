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
Case 0, the kernel at the hardware's limit: the machine's bounds, one gyro, a triad.

Every round measures this machine again (:func:`kernel_limits.measure_machine`:
dependent add and multiply latencies, the vector FP rate, the cost of a
normal as the kernel draws it) and derives the two bounds from the kernel's
own counted work (:func:`kernel_limits.limits`): the throughput bound of an
ensemble on all cores and the loop-carried latency bound of one gyro.  Then
it times the bare kernel as ``gyro_sensor`` runs it
(:class:`fast_engine.LoopStream`, rates given), for one gyro and for a triad
(three members in one lane group), so each figure can be printed against its
bound in the same round.

Times are the best of a few calls, in wall seconds (what a user sees), and
beside them in the calling thread's CPU seconds (``time.thread_time``: the
time another process took the core away is not in it, so on a shared
machine it shows whether the wall figure was disturbed).
"""

from __future__ import annotations

import os
import time
from typing import Dict, List, Sequence, Tuple

from .config import Sizes


def best_time(fn, repeats: int) -> Tuple[float, float]:
    """(best wall seconds, best thread CPU seconds) of ``fn()`` over ``repeats`` calls."""
    wall = cpu = float('inf')
    for _ in range(max(1, repeats)):
        t0, c0 = time.perf_counter(), time.thread_time()
        fn()
        c1, t1 = time.thread_time(), time.perf_counter()
        wall, cpu = min(wall, t1 - t0), min(cpu, c1 - c0)
    return wall, cpu


class KernelBench:
    """One R1 gyro and an R1 triad on the compiled kernel, compiled (or loaded) up front."""

    def __init__(self, params: str, sizes: Sizes, cores: int):
        from mems_gyro_core import fast_engine
        from mems_gyro_core.design import build_design
        from mems_gyro_core.live_sensor import member_designs
        from mems_gyro_core.params import load_config
        self.sizes = sizes
        self.cores = cores
        cfg = load_config(params, overrides={'noise.enabled': True})
        self.design = build_design(cfg)
        self.triad = member_designs(cfg.with_values({'sensor.axes': 3}))
        # the same gyro and triad without noise: what the draws cost them, side by side
        quiet = cfg.with_values({'noise.enabled': False})
        self.quiet = build_design(quiet)
        self.quiet_triad = member_designs(quiet.with_values({'sensor.axes': 3}))
        self.lanes = fast_engine.LaneArrays([self.design])
        for designs in ([self.design], self.triad, [self.quiet], self.quiet_triad):
            self._advance(designs, 256)      # compile (or load numba's cache) before timing

    @staticmethod
    def _advance(designs: Sequence, n: int) -> None:
        import numpy as np

        from mems_gyro_core import fast_engine
        stream = fast_engine.LoopStream(designs)
        stream.advance(np.zeros((len(designs), n)))

    def stream_ns(self, designs: Sequence, n: int) -> Tuple[float, float]:
        """(wall, CPU) nanoseconds per loop sample of a LoopStream of ``designs``, rates zero."""
        import numpy as np

        from mems_gyro_core import fast_engine
        rates = np.zeros((len(designs), n))
        stream = fast_engine.LoopStream(designs)   # advanced on from call to call
        wall, cpu = best_time(lambda: stream.advance(rates), self.sizes.kernel_repeats)
        return 1e9 * wall / n, 1e9 * cpu / n

    def stream_ns_on(self, axes: int, cpu: int) -> Tuple[float, float]:
        """
        stream_ns of one gyro (``axes`` 1) or the triad, this thread held on core ``cpu``.

        The cores of a shared VM can change speed, each on its own, over tens of
        seconds (case 9's ``bare_after/before`` row measures the drift during each
        run); a kernel to compare with a node pinned to ``cpu`` runs on that core,
        next to the node's run in time.
        """
        designs = [self.design] if axes == 1 else self.triad
        if not hasattr(os, 'sched_setaffinity'):
            return self.stream_ns(designs, self.sizes.kernel_samples)
        before = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {cpu})
        try:
            return self.stream_ns(designs, self.sizes.kernel_samples)
        finally:
            os.sched_setaffinity(0, before)

    def limits(self) -> Dict[str, float]:
        """Measure this machine, and the kernel's two bounds on it (kernel_limits)."""
        from . import kernel_limits
        machine = kernel_limits.measure_machine(repeats=self.sizes.kernel_repeats,
                                                scale=self.sizes.limits_scale, cores=self.cores)
        out = dict(machine)
        out.update(kernel_limits.limits(self.lanes, machine, cores=self.cores))
        return out

    def measure(self, v: Dict[str, float]) -> None:
        """Put the round's kernel figures into ``v``: bounds, one gyro, the triad, their ratios."""
        lim = self.limits()
        for key in ('normal_ns_64_lanes', 'normal_ns_1_lanes', 'add_latency_ns', 'mul_latency_ns',
                    'vector_flops_per_ns', 'flops_per_gyro_sample', 'adds', 'muls',
                    'normals_per_gyro_sample', 'throughput_ns_per_gyro_sample_per_core',
                    'throughput_bound_gyro_samples_per_s', 'chain_ops_per_sample',
                    'chain_ns_per_sample', 'latency_bound_samples_per_s', 'core_scaling'):
            v[f'limit_{key}'] = lim[key]
        n = self.sizes.kernel_samples
        v['single_ns'], v['single_cpu_ns'] = self.stream_ns([self.design], n)
        v['single_samples_per_s'] = 1e9 / v['single_ns']
        v['single/latency_bound'] = v['single_ns'] / lim['chain_ns_per_sample']
        v['single_cpu/latency_bound'] = v['single_cpu_ns'] / lim['chain_ns_per_sample']
        v['single_of_bound'] = lim['chain_ns_per_sample'] / v['single_ns']
        v['triad_ns'], v['triad_cpu_ns'] = self.stream_ns(self.triad, n)
        v['triad_of_bound'] = lim['chain_ns_per_sample'] / v['triad_ns']
        v['triad/single'] = v['triad_ns'] / v['single_ns']
        v['triad_cpu/single_cpu'] = v['triad_cpu_ns'] / v['single_cpu_ns']
        v['single_quiet_ns'] = self.stream_ns([self.quiet], n)[0]
        v['triad_quiet_ns'] = self.stream_ns(self.quiet_triad, n)[0]
        v['single_quiet/latency_bound'] = v['single_quiet_ns'] / lim['chain_ns_per_sample']
        v['triad_quiet/single_quiet'] = v['triad_quiet_ns'] / v['single_quiet_ns']
        # what the noise adds to a sample, against its draws at the rate the kernel draws them
        for key, members in (('single', 1), ('triad', len(self.triad))):
            v[f'{key}_noise_ns'] = v[f'{key}_ns'] - v[f'{key}_quiet_ns']
            v[f'{key}_draws_ns'] = (members * lim['normals_per_gyro_sample']
                                    * lim['normal_ns_1_lanes' if members == 1
                                          else 'normal_ns_64_lanes'])


def _single_note(m: Dict[str, float]) -> str:
    chain, cpu, wall = m['limit_chain_ns_per_sample'], m['single_cpu_ns'], m['single_ns']
    draws = m.get('limit_normals_per_gyro_sample', 3.0) * m['limit_normal_ns_1_lanes']
    text = (f"One gyro: {wall:.0f} ns per sample in wall time, {cpu:.0f} ns in its thread's CPU "
            f'time, against a latency bound of {chain:.1f} ns (a chain of '
            f'{m["limit_chain_ops_per_sample"]:.0f} dependent operations at '
            f'{m["limit_add_latency_ns"]:.2f} ns per add, {m["limit_mul_latency_ns"]:.2f} ns per '
            f'multiply): {cpu / chain:.2f} x in CPU time. ')
    if wall > 1.3 * cpu:
        text += (f'The wall figure is {wall / cpu:.1f} x the CPU one: other processes had the '
                 'core for that share of the run. ')
    if cpu > 1.5 * chain:
        text += (f"Neither the chain nor the one lane's draws ({draws:.1f} ns for its normals) "
                 f'account for the {cpu:.0f} ns: the other {cpu - max(chain, draws):.0f} ns per '
                 'sample are work the bound does not count, off the loop-carried chain and not '
                 "overlapped with it (the lane buffer's loads and stores, the per-block add-on "
                 "and output decimation, LoopStream's chunk set-up): the kernel's code, not "
                 'the machine, bounds it. ')
    if 'single_quiet_ns' in m:
        text += _noise_split(m['single_quiet_ns'], m['single_noise_ns'], m['single_draws_ns'],
                             f' ({m["single_quiet/latency_bound"]:.2f} x the latency bound)')
        text += '.'
    return text.rstrip()


def _noise_split(quiet_ns: float, noise_ns: float, draws_ns: float, aside: str = '') -> str:
    """Say what the noise adds to a sample, against its draws at the kernel's rate of drawing."""
    overlap = 1.0 - noise_ns / draws_ns if draws_ns > 0 else 0.0
    hidden = (f'{overlap:.0%} of the draws overlap the rest of the sample' if overlap > 0.05
              else 'the draws do not overlap the rest of the sample')
    return (f'Without noise the sample takes {quiet_ns:.1f} ns{aside}; the noise adds '
            f'{noise_ns:.1f} ns, against {draws_ns:.1f} ns of draws at the rate the kernel draws '
            f'them, so {hidden}')


def findings(m: Dict[str, float], ncpu: int, load: str = '') -> List[str]:
    """Say what bounds each kernel figure that misses its target (medians ``m`` of a run)."""
    notes = []
    if 'single_ns' in m and (m['single/latency_bound'] > 1.5
                             or m.get('single_cpu/latency_bound', 0.0) > 1.5):
        notes.append(_single_note(m))
    if 'triad_ns' in m and (m['triad/single'] > 2.0 or m['triad_cpu/single_cpu'] > 2.0):
        text = (f'Triad: {m["triad/single"]:.2f} x one gyro per sample in wall time, '
                f'{m["triad_cpu/single_cpu"]:.2f} x in CPU time. ')
        if 'triad_quiet_ns' in m:
            quiet = m['triad_quiet/single_quiet']
            text += (_noise_split(m['triad_quiet_ns'], m['triad_noise_ns'], m['triad_draws_ns'],
                                  f' ({quiet:.2f} x one gyro without noise: its three chains '
                                  + ('interleave)' if quiet <= 2.0 else 'do not interleave)'))
                     + '. The draws are '
                     'work per member, not a chain: three members draw three times the '
                     f'normals, and the noise alone is {m["triad_noise_ns"] / m["single_ns"]:.2f} '
                     "x one gyro's whole sample.")
        else:
            text += 'Its three chains do not interleave within the lane loop.'
        notes.append(text)
    bound = m.get('limit_throughput_bound_gyro_samples_per_s')
    if bound and 'ensemble_fast_gyro_samples_per_s' in m:
        fast, one = m['ensemble_fast_gyro_samples_per_s'], m['ensemble_fast_1thread']
        if fast < 60e6:
            per_core = m['limit_throughput_ns_per_gyro_sample_per_core']
            notes.append(
                f'Ensemble: {fast / 1e6:.1f} M gyro-samples/s on {ncpu} threads, '
                f'{fast / bound:.2f} of the throughput bound {bound / 1e6:.0f} M '
                f'({per_core:.1f} ns per gyro-sample and core: '
                f'{m["limit_normals_per_gyro_sample"]:.0f} normals at '
                f'{m["limit_normal_ns_64_lanes"]:.2f} ns and '
                f'{m["limit_flops_per_gyro_sample"]:.0f} flops at '
                f'{m["limit_vector_flops_per_ns"]:.1f} flops/ns); one thread '
                f"{one / 1e6:.1f} M, {one / (bound / ncpu):.2f} of one core's share. The "
                f'target 60 M is {60e6 / bound:.2f} of the bound: '
                + ("the machine allows it; the lane loop's uncounted work (as for one gyro) "
                   'takes the rest.' if 60e6 < bound else 'above what this machine allows.'))
        if m.get('ensemble_fast/1thread', 2.0) < 1.9:
            scaling = m.get('limit_core_scaling')
            machine = (f'the machine itself gave {scaling:.2f} x one core with {ncpu} cores busy '
                       'at once on plain arithmetic (case 0), so the threads got '
                       f'{m["ensemble_fast/1thread"] / scaling:.2f} of what its cores allowed'
                       if scaling else 'the second core was not free')
            notes.append(f'Ensemble threads: {m["ensemble_fast/1thread"]:.2f} x from one thread '
                         f"to {ncpu}: {machine}; the machine's load average at the rounds' "
                         f'starts: {load}.')
    return notes
