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
The adaptive add-on of Park & Horowitz as a step object: band-pass and adaptation law.

It estimates rate and quadrature from u_C (eq. 12) and hands the
controller a compensation per block, ``addon.staleness_blocks`` blocks late;
what the add-on node runs, one sample at a time.
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

from .block_types import AddonCoefficients, Compensation
from .demodulator import PairDecimator
from .design import LoopDesign
from .filters import SOSFilter
from .loop_errors import InputError, ProtocolError
from .loop_math import adaptation_law, addon_input, estimates_si, phase_value


class AdaptiveAddon:
    """Band-pass filter and parameter adaptation law (eq. 12) on u_C."""

    def __init__(self, design: LoopDesign):
        d = design
        s = d.scales
        a = d.cfg.addon
        self.design = d
        self._c = AddonCoefficients(
            bandpass=d.bandpass, inv_force=1.0 / s.force_n,
            law_rate=d.law_rate, law_quad=d.law_quad,
            w0=s.omega0_rad_s, half_w0=0.5 * s.omega0_rad_s,
            block=d.block_samples, staleness=d.staleness_blocks,
            initial=(s.rate_to_nd(a.initial_rate_rad_s),
                     s.quadrature_from_rate_si(a.initial_quadrature_rad_s)),
            drive=None if d.drive is None else (d.drive.law_rate, d.drive.law_quad))
        self._n = d.samples_per_cycle
        self._bpf = SOSFilter(d.bandpass)
        self.rate, self.quad = self._c.initial
        self._block = d.block_samples
        self._stale = d.staleness_blocks
        self._out = PairDecimator(d.outputs)
        self._imu = PairDecimator(d.imu_outputs)
        self.k = 0
        self.estimate: Optional[Tuple[float, float]] = None
        self.imu_estimate: Optional[Tuple[float, float]] = None
        self.e_b = 0.0
        self._finite = math.isfinite

    def coefficients(self) -> AddonCoefficients:
        return self._c

    @property
    def index(self) -> int:
        """Return the index j of the last estimate (stamp ``design.outputs.stamp_ns(j)``)."""
        return self._out.index

    @property
    def imu_index(self) -> int:
        """Return the index j of the last imu output (stamp ``design.imu_outputs.stamp_ns(j)``)."""
        return self._imu.index

    def step(self, k: int, u_c_n: float, regressor=None) -> Optional[Compensation]:
        """
        Process u_C of sample k; returns the block's compensation at a block end.

        ``regressor``: with the drive loop, the (cos, sin) force_balance built
        f_hat of sample k from (:attr:`ForceBalanceController.regressor`).

        After the call, ``self.estimate`` holds the SI (rate, quadrature)
        output when sample k closes an output interval, else None, and
        ``self.imu_estimate`` likewise for the imu output.
        """
        if k != self.k:
            raise ProtocolError(f'add-on got u_C of sample {k}, expected {self.k}'
                                + (' (duplicate)' if k < self.k else ' (gap)'))
        if not self._finite(u_c_n):
            raise InputError(f'non-finite u_C at sample {k}: {u_c_n}')
        c = self._c
        if c.drive is None:
            p = k % self._n
            lr, lq = c.law_rate[p], c.law_quad[p]
        else:
            if regressor is None or not (self._finite(regressor[0])
                                         and self._finite(regressor[1])):
                raise InputError(f'sample {k}: missing or non-finite regressor {regressor} '
                                 '(drive.enabled)')
            lr = phase_value(c.drive[0], regressor[0], regressor[1])
            lq = phase_value(c.drive[1], regressor[0], regressor[1])
        eb = self._bpf.step(addon_input(u_c_n, c.inv_force))
        self.e_b = eb
        r, q = adaptation_law(self.rate, self.quad, lr, lq, eb)
        self.rate = r
        self.quad = q
        m = self._out.push(r, q)
        self.estimate = None if m is None else estimates_si(m[0], m[1], c.w0, c.half_w0)
        m = self._imu.push(r, q)
        self.imu_estimate = None if m is None else estimates_si(m[0], m[1], c.w0, c.half_w0)
        self.k = k + 1
        if (k + 1) % self._block == 0:
            rate_si, quad_si = estimates_si(r, q, c.w0, c.half_w0)
            return Compensation((k + 1) + self._stale * self._block, rate_si, quad_si)
        return None
