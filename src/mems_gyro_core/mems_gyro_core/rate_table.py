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
The scenario's true rate by chunks of loop samples, for the compiled runners.

The plain engine gets each sample's rate from :class:`blocks.RateHold` fed
by the scenario sampler, one sample at a time; :class:`RateTable` gives the
same floats for a whole chunk at once (each held segment filled in one run),
and :class:`_TrueRateMeans` averages them into the ``rate_input`` stream as
:class:`blocks.OutputDecimator` does.  Held bit-equal by ``test_fast_engine``
and ``test_rate_hold_fill``.
"""

from __future__ import annotations

import numpy as np

from .design import LoopDesign
from .jit import jit_kernel
from .loop_errors import InputError, ProtocolError
from .scenario import ScenarioSampler


def profile_values(sc, sampler: ScenarioSampler, j0: int, j1: int) -> np.ndarray:
    """
    Return ``[sampler.sample(j)[1] for j in range(j0, j1)]``, vectorised where exact.

    ``sc`` is the sampler's ScenarioParams.

    constant, step and ramp are elementwise comparisons, ``-`` and ``*`` on
    t = j / f_r, which numpy computes exactly as Python does; their sum is
    taken left to right from 0 like Python's ``sum``.  Other components
    (sine, chirp, csv: libm or bisect) are evaluated by the scenario's own
    profile function, sample by sample.  ``test_fast_engine`` holds both equal.
    """
    t = np.arange(j0, j1, dtype=np.float64) / sampler.rate_hz
    total = np.zeros(len(t))
    parts = {}
    for comp in sc.components:
        if comp == 'constant':
            parts[comp] = np.full(len(t), sc.constant_rate_rad_s)
        elif comp == 'step':
            parts[comp] = np.where(t >= sc.step_time_s, sc.step_rate_rad_s, 0.0)
        elif comp == 'ramp':
            parts[comp] = np.where(t >= sc.ramp_start_s,
                                   sc.ramp_slope_rad_s2 * (np.minimum(t, sc.ramp_end_s)
                                                           - sc.ramp_start_s), 0.0)
        else:
            return np.array([float(sampler.profile(j / sampler.rate_hz)) for j in range(j0, j1)],
                            dtype=np.float64)
    for comp in sc.components:
        total = total + parts[comp]
    return total


@jit_kernel
def _stamp(k, period_ns):  # pragma: no cover - compiled
    """Return stamp(k) = rint(k * period_ns): the one expression every sample's time comes from."""
    return np.int64(np.rint(k * period_ns))


@jit_kernel
def _first_at(k0, period_ns, s, lo, hi):  # pragma: no cover - compiled
    """
    Return the first i in [lo, hi] with stamp(k0 + i) >= s (hi if none below it).

    Requires lo == 0 or stamp(k0 + lo - 1) < s.  stamp is non-decreasing in k (a product by a
    positive float and rint are monotone), so the guess from the inverse only saves steps: the
    two walks that follow it decide on stamp itself, so the segment split falls between the
    very samples a per-sample walk would put on either side of ``s``.
    """
    i = np.int64(np.ceil((s - 0.5) / period_ns)) - k0
    i = min(max(i, lo), hi)
    while i > lo and _stamp(k0 + i - 1, period_ns) >= s:
        i -= 1
    while i < hi and _stamp(k0 + i, period_ns) < s:
        i += 1
    return i


@jit_kernel
def _hold(k0, period_ns, stamps, values, bits, out):  # pragma: no cover - compiled
    """
    RateHold: out[i] = the value of the last scenario sample stamped at or before stamp(k0 + i).

    stamp(k) = rint(k * period_ns) (round half to even, like Python's round and numpy's rint);
    a sample before stamps[0] holds values[0], one at or after stamps[-1] holds values[-1]
    (RateTable passes stamps that start at or before stamp(k0) and end after the last sample).
    Each held run's first and last sample are found once (:func:`_first_at`) and the run is
    filled by one slice assignment: rounding every sample's time was gyro_sensor's main
    overhead over the kernel (issue 9). A run is as many consecutive scenario samples as hold
    the same value, ``bits`` (``values`` viewed as int64) saying which: 0.0 and -0.0 compare
    equal as floats but are not one value here. A constant rate, or a step long past (R1's
    scenario), is then one run per chunk, with no stamp walk inside it.
    """
    n = out.shape[0]
    last = stamps.shape[0] - 1
    i = 0
    j = 0
    while i < n:
        ts = _stamp(k0 + i, period_ns)
        while j < last and stamps[j + 1] <= ts:
            j += 1
        e = j
        while e < last and bits[e + 1] == bits[j]:
            e += 1
        end = n if e == last else _first_at(k0, period_ns, stamps[e + 1], i + 1, n)
        out[i:end] = values[j]       # a fill numba vectorises (a scalar loop it did not)
        i = end
        j = e


class RateTable:
    """
    The scenario's rate at each loop sample, as ``engine.run_loop`` gets it from RateHold.

    Sample k's rate is that of the last scenario sample stamped at or before
    stamp(k) (a later one exists: the sampler never ends).  Stamps are
    computed from indices with numpy's rint (round half to even, like
    Python's round) and the values by :func:`profile_values`, so they are
    the same integers and floats as the sampler's.  A rate source: any object
    with this ``rates`` method can stand in for it.
    """

    def __init__(self, d: LoopDesign):
        self._sampler = ScenarioSampler(d.cfg)
        self._scenario = d.cfg.scenario
        self._period_ns = d.timebase.period_ns
        self._ns = 1e9 / self._sampler.rate_hz

    def rates(self, k0: int, k1: int) -> np.ndarray:
        t_first = int(round(k0 * self._period_ns))
        t_last = int(round((k1 - 1) * self._period_ns))
        j0 = max(0, int(t_first // self._ns) - 2)
        j1 = int(t_last // self._ns) + 4
        stamps = np.rint(np.arange(j0, j1, dtype=np.float64) * self._ns).astype(np.int64)
        if stamps[0] > t_first or stamps[-1] <= t_last:  # pragma: no cover - a margin of 2
            raise ProtocolError(f'no rate_input sample held at {t_first}..{t_last} ns')
        if len(stamps) > 1 and not (np.diff(stamps) > 0).all():
            raise ProtocolError('rate_input stamps not increasing (scenario.sample_rate_hz too '
                                'high)')
        values = profile_values(self._scenario, self._sampler, j0, j1)
        if not np.isfinite(values).all():
            raise InputError('non-finite rate_input')
        out = np.empty(k1 - k0)
        _hold(k0, self._period_ns, stamps, values, values.view(np.int64), out)
        return out


@jit_kernel
def _decimate(values, length, count, total, out, ends):  # pragma: no cover - compiled
    """
    OutputDecimator.push over ``values``: state (length, count, total); means into ``out``.

    ``ends[e]`` is the length of the interval after the e-th one this call closes; returns
    the number of means written.
    """
    n_out = 0
    c = count[0]
    acc = total[0]
    ln = length[0]
    e = 0
    for i in range(values.shape[0]):
        acc += values[i]
        c += 1
        if c == ln:
            out[n_out] = acc / c
            n_out += 1
            ln = ends[e]
            e += 1
            c = 0
            acc = 0.0
    count[0] = c
    total[0] = acc
    length[0] = ln
    return n_out


class _TrueRateMeans:
    """The engine's ``rate_input`` stream: the true rate averaged like the estimates."""

    def __init__(self, schedule, n: int):
        self.schedule = schedule
        n_out = schedule.outputs_in(n)
        self.out = np.empty(n_out + 2)
        self.n = 0
        self.j = 0
        self.length = np.array([schedule.end(1)], dtype=np.int64)
        self.count = np.zeros(1, dtype=np.int64)
        self.total = np.zeros(1)

    def push(self, values: np.ndarray) -> None:
        s = self.schedule
        j = self.j
        k_max = len(values) // int(s.samples_per_output) + 3
        ends = np.array([s.end(j + e + 2) - s.end(j + e + 1) for e in range(k_max)],
                        dtype=np.int64)
        made = _decimate(values, self.length, self.count, self.total, self.out[self.n:], ends)
        self.n += made
        self.j += made
