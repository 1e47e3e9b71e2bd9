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
The loop's readout: the conventional demodulator and the decimators of every estimate.

Averaging over each output interval (rather than picking a sample) keeps the
2 w_x ripple of the raw estimates out of the published topics; the
force-balance controller and the add-on both decimate through these.
"""

from __future__ import annotations

from typing import Optional, Tuple

from .block_types import DemodulatorCoefficients
from .design import LoopDesign
from .filters import SOSFilter
from .loop_math import demodulator_inputs, estimates_si, interval_mean, phase_value
from .timebase import OutputSchedule


class OutputDecimator:
    """
    Mean over each output interval, closed at the exact output instants j / f_o.

    The estimate topics run at output_rate_hz and imu/data_raw at imu.rate_hz;
    a mean (rather than a pick) keeps the 2 w_x ripple of the raw estimate
    from aliasing into them, and an interval of 121 or 122 samples (R1, 10 kHz)
    keeps the stamps on the exact instants.  After a push that closes an
    interval, ``index`` is that output's j (stamp ``schedule.stamp_ns(j)``).
    """

    __slots__ = ('schedule', 'index', '_acc', '_count', '_length')

    def __init__(self, schedule: OutputSchedule):
        self.schedule = schedule
        self.index = 0
        self._acc = 0.0
        self._count = 0
        self._length = schedule.end(1)

    def push(self, x: float) -> Optional[float]:
        self._acc += x
        self._count += 1
        if self._count == self._length:
            m = interval_mean(self._acc, self._count)
            j = self.index + 1
            self.index = j
            s = self.schedule
            self._length = s.end(j + 1) - s.end(j)
            self._acc = 0.0
            self._count = 0
            return m
        return None


class PairDecimator:
    """
    Two signals averaged over the same output intervals (rate and quadrature): one push each.

    The same arithmetic as two :class:`OutputDecimator`, in one call: the
    step objects push a pair every sample.
    """

    __slots__ = ('schedule', 'index', '_acc_a', '_acc_b', '_count', '_length')

    def __init__(self, schedule: OutputSchedule):
        self.schedule = schedule
        self.index = 0
        self._acc_a = 0.0
        self._acc_b = 0.0
        self._count = 0
        self._length = schedule.end(1)

    def push(self, a: float, b: float) -> Optional[Tuple[float, float]]:
        self._acc_a += a
        self._acc_b += b
        self._count += 1
        if self._count == self._length:
            n = self._count
            means = interval_mean(self._acc_a, n), interval_mean(self._acc_b, n)
            j = self.index + 1
            self.index = j
            s = self.schedule
            self._length = s.end(j + 1) - s.end(j)
            self._acc_a = 0.0
            self._acc_b = 0.0
            self._count = 0
            return means
        return None


class ConventionalDemodulator:
    """cos/sin demodulation and Butterworth low-pass of the balancing force (Sec. III-B)."""

    def __init__(self, design: LoopDesign):
        d = design
        dd = d.drive
        self._c = DemodulatorCoefficients(
            lowpass=d.lowpass, demod_rate=d.demod_rate, demod_quad=d.demod_quad,
            w0=d.scales.omega0_rad_s, half_w0=0.5 * d.scales.omega0_rad_s,
            drive=None if dd is None else (dd.demod_rate, dd.demod_quad))
        self._n = d.samples_per_cycle
        self._lr = SOSFilter(d.lowpass)
        self._lq = SOSFilter(d.lowpass)
        self._out = PairDecimator(d.outputs)
        self.rate = 0.0
        self.quadrature = 0.0

    def coefficients(self) -> DemodulatorCoefficients:
        return self._c

    @property
    def index(self) -> int:
        """Return the index j of the last output (see :class:`OutputDecimator`)."""
        return self._out.index

    def step(self, k: int, u: float, ref: Optional[Tuple[float, float]] = None
             ) -> Optional[Tuple[float, float]]:
        """
        Feed the nondimensional balancing force of sample k.

        ``ref``: with the drive loop, the demodulator's (cos, sin) of the
        sample's drive phase (:func:`loop_math.drive_reference`).  Returns
        the SI (rate, quadrature) readout when sample k closes an output
        interval, else None.
        """
        c = self._c
        if c.drive is None:
            p = k % self._n
            dr, dq = c.demod_rate[p], c.demod_quad[p]
        else:
            dr = phase_value(c.drive[0], ref[0], ref[1])
            dq = phase_value(c.drive[1], ref[0], ref[1])
        xr, xq = demodulator_inputs(u, dr, dq)
        r = self._lr.step(xr)
        q = self._lq.step(xq)
        self.rate = r
        self.quadrature = q
        m = self._out.push(r, q)
        if m is None:
            return None
        return estimates_si(m[0], m[1], c.w0, c.half_w0)
