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
What bounds the compiled kernel on this machine: its work counted, the machine measured.

Two bounds, from the kernel's own code and from measurements of this
machine, so that every kernel figure of the bench can be read as a fraction
of what the hardware allows:

* **throughput** (many independent gyros, the ensemble): a gyro-sample costs
  at least its Gaussian draws at the cost of one draw as the kernel draws
  them, plus its floating-point operations at the machine's measured vector
  rate.  The operations are counted from the kernel itself: its per-sample
  lane function ``kernel._sample`` is run once in plain Python on traced
  numbers (:class:`Traced`), every loop_math function it inlines in its
  plain form, so each add, multiply and divide it executes is counted.
* **latency** (one gyro, what ``gyro_sensor`` runs): a sample cannot take
  less than the loop-carried chain of dependent operations from one
  sample's state to the next one's, each at its measured latency.  The chain
  is traced the same way over many samples: each traced number carries the
  length of the longest chain behind it.

Both are lower bounds a real kernel only approaches: loads, stores, loop
control and the rare per-block work are not counted.
"""

from __future__ import annotations

import inspect
import math
import os
import statistics
import threading
import time
import types
from typing import Dict, Tuple

from mems_gyro_core import kernel, loop_math
from mems_gyro_core.jit import jit_kernel
from mems_gyro_core.normals import pcg64_states
import numpy as np

_INLINED = ('_sos', '_measure', '_drift', '_advance', '_c_in', '_c_out', '_demod_in', '_a_in',
            '_law', '_tab')
_HELPERS = ('_section', '_filter', 'state_row0', 'input_row0', 'table_row0',
            'coefficient_rows', 'state_rows')


class Traced:
    """A float that counts the operations made on it and the chain of operations behind it."""

    __slots__ = ('v', 'depth', 'book')

    def __init__(self, v: float, book: 'OpBook', depth: float = 0.0):
        self.v = float(v)
        self.book = book
        self.depth = depth

    def _op(self, other, kind: str, fn):
        b = self.book
        b.counts[kind] += 1
        if isinstance(other, Traced):
            d, ov = max(self.depth, other.depth), other.v
        else:
            d, ov = self.depth, other
        return Traced(fn(self.v, ov), b, d + b.latency[kind])

    def __add__(self, o):
        return self._op(o, 'add', lambda a, b: a + b)

    def __radd__(self, o):
        return self._op(o, 'add', lambda a, b: b + a)

    def __sub__(self, o):
        return self._op(o, 'add', lambda a, b: a - b)

    def __rsub__(self, o):
        return self._op(o, 'add', lambda a, b: b - a)

    def __mul__(self, o):
        return self._op(o, 'mul', lambda a, b: a * b)

    def __rmul__(self, o):
        return self._op(o, 'mul', lambda a, b: b * a)

    def __truediv__(self, o):
        return self._op(o, 'div', lambda a, b: a / b)

    def __rtruediv__(self, o):
        return self._op(o, 'div', lambda a, b: b / a)

    def __neg__(self):
        self.book.counts['neg'] += 1
        return Traced(-self.v, self.book, self.depth + self.book.latency['neg'])

    def __float__(self):
        return self.v


class OpBook:
    """Counts of traced operations by kind, and the latency each adds to a chain."""

    def __init__(self, latency: Dict[str, float]):
        self.latency = {'add': 1.0, 'mul': 1.0, 'div': 1.0, 'neg': 0.0, **latency}
        self.counts = {'add': 0, 'mul': 0, 'div': 0, 'neg': 0}

    @property
    def flops(self) -> int:
        c = self.counts
        return c['add'] + c['mul'] + c['div']


def _plain(fn):
    return getattr(fn, 'py_func', fn)


def _rebound(fn, g):
    """Plain ``fn`` with the globals ``g`` (its default arguments kept)."""
    py = _plain(fn)
    return types.FunctionType(py.__code__, g, py.__name__, py.__defaults__)


def _traced_sample():
    """``kernel._sample`` as plain Python, calling the plain loop_math functions."""
    g = dict(kernel.__dict__)
    for name in _INLINED:
        g[name] = _plain(g[name])
    for name in _HELPERS:
        g[name] = _rebound(g[name], g)
    return _rebound(kernel._sample, g), g


def _lane_buffer(lanes, design_rows: Tuple[int, int, int], book: OpBook, phase: int):
    """One lane's buffer of traced numbers, from the kernel's arrays of one gyro."""
    nc, nl, nb = design_rows
    sample, g = _traced_sample()
    o, ox, ot = g['state_row0'](nc, nl, nb), g['input_row0'](nc, nl, nb), g['table_row0'](nc, nl,
                                                                                          nb)
    buf = np.empty((ot + kernel.N_TAB, 1), dtype=object)
    ncf = lanes.cf.shape[0]
    for r in range(ncf):
        buf[r, 0] = Traced(lanes.cf[r, 0], book)
    for r in range(lanes.st.shape[0]):
        buf[o + r, 0] = Traced(lanes.st[r, 0], book)
    for r in range(kernel.N_X):
        buf[ox + r, 0] = Traced(0.1, book)
    for r in range(kernel.N_TAB):
        buf[ot + r, 0] = Traced(lanes.tab[r, phase, 0], book)
    return sample, buf, (o, ox, ot)


def _call(sample, lanes, k: int, buf) -> None:
    """
    Call the traced ``_sample`` for one lane: section counts from ``lanes``, features off.

    Arguments are given by name, so a compile-time feature switch added to
    the kernel (a tuple argument ending in ``_t``) is passed empty: off, as
    R1 runs; an argument with a default keeps it.
    """
    ot = _plain(kernel.table_row0)(lanes.nc, lanes.nl, lanes.nb)
    # one lane reads its drive phase's tables in place (kernel._tab): a view of the buffer's
    # table rows as the (phase, row, lane) array, phase 0 being the one the caller wrote
    given = {'W': 1, 'nc_t': (0,) * lanes.nc, 'nl_t': (0,) * lanes.nl, 'nb_t': (0,) * lanes.nb,
             'k': k, 'drift': lanes.drift, 'period_s': lanes.period_s,
             'noise_on': lanes.noise, 'b': buf, 't': buf[ot:ot + kernel.N_TAB][None, :, :],
             'p': 0}
    params = inspect.signature(sample).parameters.values()
    sample(**{p.name: given.get(p.name, ()) for p in params
              if p.name in given or p.default is inspect.Parameter.empty})


def count_kernel_ops(lanes) -> Dict[str, float]:
    """Operations of one gyro-sample in the kernel's lane loop (``lanes``: a LaneArrays of one)."""
    book = OpBook({})
    rows = (lanes.nc, lanes.nl, lanes.nb)
    sample, buf, _ = _lane_buffer(lanes, rows, book, 0)
    _call(sample, lanes, 5, buf)
    return {**book.counts, 'flops': book.flops}


def critical_path(lanes, latency: Dict[str, float], samples: int = 256) -> float:
    """Loop-carried chain of one sample [the unit of ``latency``], over ``samples`` samples."""
    book = OpBook(latency)
    rows = (lanes.nc, lanes.nl, lanes.nb)
    sample, buf, (o, ox, ot) = _lane_buffer(lanes, rows, book, 0)
    start = None
    warm = samples // 4
    for k in range(samples):
        p = k % lanes.n_phase
        for r in range(kernel.N_TAB):
            buf[ot + r, 0] = Traced(lanes.tab[r, p, 0], book)
        for r in range(kernel.N_X):
            buf[ox + r, 0] = Traced(0.1, book)    # the draws and the rate: inputs, no chain
        if k == warm:
            start = buf[o + kernel.S_Y, 0].depth
        _call(sample, lanes, k, buf)
    return (buf[o + kernel.S_Y, 0].depth - start) / (samples - warm)


# ---------------------------------------------------------------------------
# this machine, measured
# ---------------------------------------------------------------------------
@jit_kernel
def _add_chain(n, x):  # pragma: no cover - compiled
    a = x
    for _ in range(n):
        a = a + 1e-9
        a = a + 1e-9
        a = a + 1e-9
        a = a + 1e-9
    return a


@jit_kernel
def _mul_chain(n, x):  # pragma: no cover - compiled
    a = x
    for _ in range(n):
        a = a * 0.9999999
        a = a * 1.0000001
        a = a * 0.9999999
        a = a * 1.0000001
    return a


_FP_LANES = 64


@jit_kernel
def _fp_throughput(n, seed):  # pragma: no cover - compiled
    """Eight independent multiply-add chains on 64 lanes: only the FP ports limit it."""
    b = np.zeros((8, _FP_LANES))
    for r in range(8):
        for m in range(_FP_LANES):
            b[r, m] = seed + r + m
    for _ in range(n):
        for m in range(_FP_LANES):
            b[0, m] = b[0, m] * 0.999999 + 1e-7
            b[1, m] = b[1, m] * 0.999999 + 1e-7
            b[2, m] = b[2, m] * 0.999999 + 1e-7
            b[3, m] = b[3, m] * 0.999999 + 1e-7
            b[4, m] = b[4, m] * 0.999999 + 1e-7
            b[5, m] = b[5, m] * 0.999999 + 1e-7
            b[6, m] = b[6, m] * 0.999999 + 1e-7
            b[7, m] = b[7, m] * 0.999999 + 1e-7
    return b.sum()


@jit_kernel
def _draw(n, st, out):  # pragma: no cover - compiled
    """Three normals per lane and sample, drawn by the kernel's own noise loop."""
    for _ in range(n):
        kernel._draw3(st, out, 0, st.shape[1])


def _best(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def core_scaling(cores: int, repeats: int = 3, scale: float = 1.0) -> float:
    """
    How many cores' worth of arithmetic ``cores`` threads get at once, each pinned to its own CPU.

    The most that threads can give over one thread on this machine: the
    cores of a shared VM need not each deliver a whole core while all are
    busy, and /proc/stat need not show the steal.  ``_fp_throughput`` (no
    memory traffic, no GIL) runs alone on each CPU, then on all at once,
    then alone again; a round's figure is the sum over the threads of (its
    CPU's mean time alone, before and after / its time beside the others):
    1.0 for one core, ``cores`` for cores that never slow each other.  The
    alone runs bracket the together run, so a machine whose speed drifts
    during the round moves both sides alike; one timed alone long before
    the together run read above ``cores`` when the machine sped up between.
    The median of the rounds.
    """
    cpus = sorted(os.sched_getaffinity(0))[:cores]
    if len(cpus) < 2:
        return 1.0
    # ten times the FP-rate run's length (about 20 ms at the bench's scale): a core of a
    # shared VM changes speed from one run of a few ms to the next, and one short lucky
    # run beside the other read as more than a whole core
    m = max(100, int(2_000_000 * scale))
    _fp_throughput(10, 1.0)
    before = os.sched_getaffinity(0)

    def pinned(cpu, out, i):
        os.sched_setaffinity(0, {cpu})    # this thread only (Linux)
        t0 = time.perf_counter()
        _fp_throughput(m, 1.0 + i)
        out[i] = time.perf_counter() - t0

    def alone():
        times = [0.0] * len(cpus)
        for i, cpu in enumerate(cpus):
            pinned(cpu, times, i)
        return times
    rounds = []
    try:
        for _ in range(repeats):
            first = alone()
            beside = [0.0] * len(cpus)
            threads = [threading.Thread(target=pinned, args=(c, beside, i))
                       for i, c in enumerate(cpus)]
            for th in threads:
                th.start()
            for th in threads:
                th.join()
            last = alone()
            rounds.append(sum(0.5 * (a + b) / t for a, b, t in zip(first, last, beside)))
    finally:
        os.sched_setaffinity(0, before)
    return statistics.median(rounds)


def measure_machine(repeats: int = 3, scale: float = 1.0, cores: int = 1) -> Dict[str, float]:
    """
    Latencies of a dependent add and multiply, the vector FP rate, the cost of a draw [ns].

    With ``cores`` > 1 also what that many cores give at once (:func:`core_scaling`).
    """
    n = max(1000, int(20_000_000 * scale))
    _add_chain(10, 1.0)
    _mul_chain(10, 1.0)
    add_ns = _best(lambda: _add_chain(n, 1.0), repeats) / (4 * n) * 1e9
    mul_ns = _best(lambda: _mul_chain(n, 1.0), repeats) / (4 * n) * 1e9
    m = max(100, int(200_000 * scale))
    _fp_throughput(10, 1.0)
    flops_per_ns = 16 * _FP_LANES * m / (_best(lambda: _fp_throughput(m, 1.0), repeats) * 1e9)
    out = {'add_latency_ns': add_ns, 'mul_latency_ns': mul_ns,
           'vector_flops_per_ns': flops_per_ns}
    for lanes in (64, 1):
        st = pcg64_states(list(range(lanes)))
        acc = np.zeros((3, lanes))
        _draw(2, st, acc)
        k = max(100, int(1_000_000 * scale) // lanes)
        out[f'normal_ns_{lanes}_lanes'] = _best(lambda: _draw(k, st, acc), repeats) / (
            3 * k * lanes) * 1e9
    out['core_scaling'] = core_scaling(cores, repeats, scale)
    return out


def limits(lanes, machine: Dict[str, float], cores: int = 2) -> Dict[str, float]:
    """Give the two bounds of the kernel on ``lanes`` (LaneArrays of one gyro) here."""
    ops = count_kernel_ops(lanes)
    normals = 3 if lanes.noise else 0
    per_core_ns = (normals * machine['normal_ns_64_lanes']
                   + ops['flops'] / machine['vector_flops_per_ns'])
    chain_ns = critical_path(lanes, {'add': machine['add_latency_ns'],
                                     'mul': machine['mul_latency_ns'],
                                     'div': 4.0 * machine['mul_latency_ns'], 'neg': 0.0})
    chain_ops = critical_path(lanes, {'add': 1.0, 'mul': 1.0, 'div': 1.0, 'neg': 0.0})
    return {'flops_per_gyro_sample': float(ops['flops']), 'adds': float(ops['add']),
            'muls': float(ops['mul']), 'divs': float(ops['div']),
            'normals_per_gyro_sample': float(normals),
            'throughput_ns_per_gyro_sample_per_core': per_core_ns,
            'throughput_bound_gyro_samples_per_s': cores * 1e9 / per_core_ns,
            'chain_ops_per_sample': chain_ops, 'chain_ns_per_sample': chain_ns,
            'latency_bound_samples_per_s': 1e9 / chain_ns, 'cores': float(cores)}


__all__ = ['OpBook', 'Traced', 'core_scaling', 'count_kernel_ops', 'critical_path', 'limits',
           'measure_machine',
           'loop_math']
