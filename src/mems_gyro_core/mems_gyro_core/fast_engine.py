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
The compiled runners: one gyro, a stream of chunks, an ensemble on threads.

All three drive :func:`mems_gyro_core.kernel.advance_lanes`, which runs the
step objects' arithmetic (:mod:`mems_gyro_core.loop_math`) on the engine's
schedule for M members side by side.  The kernel's coefficients, tables and
initial state are read off the step objects' public ``coefficients()``, so
the kernel cannot disagree with them about a constant, and its noise is each
member's own PCG64 stream, drawn as :class:`blocks.NoiseSource` draws it.
So every stream equals the plain engine's bit for bit
(``test_fast_engine.py``, ``test_ensemble.py``).

* :class:`LoopStream` advances M gyros by chunks of loop samples, each
  member with its own true rate: what ``gyro_sensor`` runs (one gyro, or a
  triad whose axes see the body rate through their misalignment).
* :func:`run` is the plain engine's ``run`` for one gyro (scenario or rate source).
* :func:`run_ensemble` steps a Monte Carlo lot on one true rate, its lanes
  split over threads (the kernel releases the GIL).

The lane arrays are packed by :mod:`mems_gyro_core.lane_arrays`, the stream
lives in :mod:`mems_gyro_core.loop_stream` and the rate input in
:mod:`mems_gyro_core.rate_table`; this module runs them and re-exports their
names (``fast_engine.LoopStream``, ``fast_engine.RateTable``, ...), the entry
point every caller imports.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import kernel as K
from .design import build_design, LoopDesign
from .jit import HAVE_NUMBA
from .kernel import A_CONV_Q, A_CONV_R, A_QUAD, A_RATE, B_RATE, LANES, N_A, N_B
from .lane_arrays import LaneArrays
from .loop_errors import InputError
from .loop_stream import (_max_outputs, CHUNK_SAMPLES, ChunkOutput,  # noqa: F401 - re-exported
                          LoopStream, Outputs)
from .members import check_members
from .rate_table import _TrueRateMeans, profile_values, RateTable  # noqa: F401
from .results import (DRIVE_STREAM_NAMES, EnsembleResult, IMU_STREAM, RunResult, Stream,
                      STREAM_NAMES)

#: lanes per kernel call of an ensemble: their state stays in the first-level cache
GROUP_LANES = LANES


# ---------------------------------------------------------------------------
# running
# ---------------------------------------------------------------------------
def _streams(d: LoopDesign, out_a: np.ndarray, out_b: np.ndarray, true_means: np.ndarray,
             addon: bool, member: Optional[int], drive: bool = False) -> Dict[str, Stream]:
    streams: Dict[str, Stream] = {}
    rows = {'conventional/rate_estimate': A_CONV_R, 'conventional/quadrature_estimate': A_CONV_Q}
    if addon:
        rows.update({'rate_estimate': A_RATE, 'quadrature_estimate': A_QUAD})
    if drive:
        rows.update(zip(DRIVE_STREAM_NAMES, (K.A_DAMP, K.A_DFREQ, K.A_DERR)))
    n_a = len(out_a)
    stamps_a = d.outputs.stamps_ns(np.arange(1, n_a + 1))
    for name in STREAM_NAMES + DRIVE_STREAM_NAMES:
        if name == 'rate_input' and len(true_means):
            streams[name] = Stream(stamps_a, true_means.copy())
        elif name in rows and n_a:
            v = out_a[:, rows[name], :].T if member is None else out_a[:, rows[name], member]
            streams[name] = Stream(stamps_a, np.ascontiguousarray(v))
    if addon and len(out_b):
        stamps_b = d.imu_outputs.stamps_ns(np.arange(1, len(out_b) + 1))
        v = out_b[:, B_RATE, :].T if member is None else out_b[:, B_RATE, member]
        streams[IMU_STREAM] = Stream(stamps_b, np.ascontiguousarray(v))
    return streams


def run(cfg_or_design, duration_s: Optional[float] = None, rate_source=None,
        temperature_source=None, trace_every: int = 0) -> RunResult:
    """
    One gyro, like ``engine.run`` with the same rate and temperature sources.

    With ``trace_every`` the result has ``engine.run``'s traces of the raw
    estimates (``rate_hat``, ``quad_hat``, ``t_s``: every ``trace_every``
    samples, the same numbers), so long runs that need them take the kernel.
    """
    d = cfg_or_design if isinstance(cfg_or_design, LoopDesign) else build_design(cfg_or_design)
    if not HAVE_NUMBA:  # pragma: no cover
        from . import engine
        return engine.run(d, duration_s, rate_source=rate_source,
                          temperature_source=temperature_source, trace=trace_every > 0,
                          trace_every=max(1, trace_every))
    n = d.timebase.samples_in(d.cfg.duration_s if duration_s is None else duration_s)
    t0 = time.perf_counter()
    a = LaneArrays([d])
    if temperature_source is not None:
        a.device.plants[0].temperature = temperature_source
    source = rate_source if rate_source is not None else RateTable(d)
    n_a = d.outputs.outputs_in(n)
    n_b = d.imu_outputs.outputs_in(n)
    out_a = np.zeros((n_a + 2, N_A, 1))
    out_b = np.zeros((n_b + 2, N_B, 1))
    out_t = np.zeros(((n + trace_every - 1) // trace_every if trace_every > 0 else 0, 2, 1))
    means = _TrueRateMeans(d.outputs, n)
    ja = jb = jt = 0
    for k0 in range(0, n, CHUNK_SAMPLES):
        nk = min(CHUNK_SAMPLES, n - k0)
        rates = np.ascontiguousarray(source.rates(k0, k0 + nk), dtype=np.float64)
        if rates.shape != (nk,):
            raise ValueError(f'rate source gave shape {rates.shape} for {nk} samples')
        if not np.isfinite(rates).all():
            raise InputError(f'non-finite rate from the rate source in samples {k0}..{k0 + nk}')
        means.push(rates)
        na, nb = a.advance(k0, nk, 0, 1, a.sched, rates.reshape(nk, 1), out_a[ja:], out_b[jb:],
                           trace_every=trace_every, out_t=out_t[jt:])
        ja += na
        jb += nb
        jt += a.last_traces
    _check_finite(out_a[:ja])
    wall = time.perf_counter() - t0
    traces = {}
    if trace_every > 0 and a.addon:
        s = d.scales
        traces = {'rate_hat': out_t[:jt, 0, 0] * s.omega0_rad_s,
                  'quad_hat': out_t[:jt, 1, 0] * (0.5 * s.omega0_rad_s),
                  't_s': np.arange(0, n, trace_every) * d.timebase.period_s}
    streams = _streams(d, out_a[:ja], out_b[:jb], means.out[:means.n], a.addon, 0, a.drive)
    streams.update(a.tuner_streams(d, n, 0))
    return RunResult(d, n, wall, streams, traces)


def default_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover
        return max(1, os.cpu_count() or 1)


def on_threads(groups: Sequence[Tuple[int, int]], threads: int,
               work: Callable[[int, int], None]) -> None:
    """
    Run ``work(g0, g1)`` for every group of lanes on ``threads`` threads.

    Each thread takes the next group not yet taken (a shared queue, not a
    fixed deal): a thread slowed by another process on its core takes fewer
    groups, so the threads end together.  The kernel releases the GIL, so
    the threads run at once; the first error of any thread is raised here,
    after all have ended, and stops the others at their next group.
    """
    errors: List[BaseException] = []
    queue = iter(list(groups))
    lock = threading.Lock()

    def run() -> None:
        try:
            while not errors:
                with lock:
                    g = next(queue, None)
                if g is None:
                    return
                work(*g)
        except BaseException as exc:  # pragma: no cover - re-raised below
            errors.append(exc)

    if threads <= 1:
        run()
    else:
        ts = [threading.Thread(target=run, daemon=True) for _ in range(threads)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
    if errors:
        raise errors[0]


def run_ensemble(designs: Sequence[LoopDesign], duration_s: Optional[float] = None,
                 threads: Optional[int] = None, group: int = GROUP_LANES) -> EnsembleResult:
    """
    All members on one true rate, their lanes split over ``threads`` threads.

    The lanes are cut into groups of at most ``group`` lanes, as equal as
    can be (1000 members: 16 groups of 62 or 63 lanes), and each thread
    takes the next group not yet taken and runs it through the whole run,
    chunk by chunk (the group's state stays in the first-level cache): a
    thread slowed by another process on its core takes fewer groups, so the
    threads end together.  The noise is drawn inside the kernel, so no
    thread holds the GIL nor makes a Python call per member.  Equal to the
    plain ensemble bit for bit.  The wall time counts everything after the
    designs: kernel arrays, the kernel, the streams; ``stepping_s`` the
    threads' span alone (from the first start to the last end).
    """
    designs = list(designs)
    check_members([d.cfg for d in designs])
    d0 = designs[0]
    n = d0.timebase.samples_in(d0.cfg.duration_s if duration_s is None else duration_s)
    M = len(designs)
    threads = max(1, min(threads or default_threads(), M))
    t0 = time.perf_counter()
    a = LaneArrays(designs)
    table = RateTable(d0)
    chunks = [(k0, min(CHUNK_SAMPLES, n - k0)) for k0 in range(0, n, CHUNK_SAMPLES)]
    rates = [np.ascontiguousarray(table.rates(k0, k0 + nk).reshape(nk, 1)) for k0, nk in chunks]
    means = _TrueRateMeans(d0.outputs, n)
    for r in rates:
        means.push(r[:, 0])
    n_a = d0.outputs.outputs_in(n)
    n_b = d0.imu_outputs.outputs_in(n)
    out_a = np.zeros((n_a + 2, N_A, M))
    out_b = np.zeros((n_b + 2, N_B, M))
    a.reserve_tunes(n)
    groups = lane_groups(M, group)
    made = [(0, 0)] * len(groups)

    def work(g0: int, g1: int) -> None:
        sched = a.sched.copy()
        ja = jb = 0
        for (k0, nk), r in zip(chunks, rates):
            na, nb = a.advance(k0, nk, g0, g1, sched, r, out_a[ja:], out_b[jb:])
            ja += na
            jb += nb
        made[groups.index((g0, g1))] = (ja, jb)

    t_step = time.perf_counter()
    on_threads(groups, threads, work)
    stepping = time.perf_counter() - t_step
    ja, jb = made[0]
    _check_finite(out_a[:ja])
    streams = _streams(d0, out_a[:ja], out_b[:jb], means.out[:means.n], a.addon, None, a.drive)
    streams.update(a.tuner_streams(d0, n, None))
    wall = time.perf_counter() - t0
    return EnsembleResult(designs, n, wall, streams, 'fast', stepping_s=stepping)


def lane_groups(members: int, group: int = GROUP_LANES) -> List[tuple]:
    """Lanes 0..members-1 cut into the fewest groups of at most ``group``, sizes within one."""
    count = -(-members // max(1, group))
    base, extra = divmod(members, count)
    out, m0 = [], 0
    for i in range(count):
        m1 = m0 + base + (1 if i < extra else 0)
        out.append((m0, m1))
        m0 = m1
    return out


def _check_finite(out: np.ndarray) -> None:
    if not np.isfinite(out).all():
        bad = np.argwhere(~np.isfinite(out))[0]
        raise InputError(f'member {bad[-1]} produced a non-finite output (the loop diverged)')
