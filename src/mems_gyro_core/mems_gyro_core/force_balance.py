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
The force-balance controller as a step object: the inner loop and its conventional readout.

u = u_C - f_hat, with u_C = -C(z) y and f_hat from the add-on's latest
compensation; what the controller node runs, one sample at a time.
"""

from __future__ import annotations

import math
from typing import List, Optional, Tuple

from .block_types import Compensation, ControllerCoefficients
from .demodulator import ConventionalDemodulator
from .design import LoopDesign
from .filters import SOSFilter
from .loop_errors import InputError, ProtocolError
from .loop_math import (controller_input, controller_output, drive_reference, force_limit,
                        phase_value, theta_from_si)


class ForceBalanceController:
    """Inner loop: u = u_C - f_hat with u_C = -C(z) y, plus the conventional readout."""

    def __init__(self, design: LoopDesign):
        d = design
        s = d.scales
        a = d.cfg.addon
        addon = bool(a.enabled)
        theta0 = ((s.rate_to_nd(a.initial_rate_rad_s),
                   s.quadrature_from_rate_si(a.initial_quadrature_rad_s)) if addon else (0.0, 0.0))
        self.design = d
        self._c = ControllerCoefficients(
            compensator=d.compensator, inv_q0=1.0 / s.length_m, force_unit=s.force_n,
            fhat_rate=d.fhat_rate, fhat_quad=d.fhat_quad,
            inv_w0=1.0 / s.omega0_rad_s, w0=s.omega0_rad_s, addon=addon,
            block=d.block_samples, staleness=d.staleness_blocks, theta0=theta0,
            force_limit=d.device.force_limit if d.device is not None else 0.0,
            drive=None if d.drive is None else (d.drive.fhat_rate, d.drive.fhat_quad,
                                                1.0 / d.cfg.gyro.drive_amplitude_m,
                                                d.drive.floor))
        self._limit = self._c.force_limit > 0.0
        self._n = d.samples_per_cycle
        self._comp = SOSFilter(d.compensator)
        self._addon = addon
        self.theta_rate, self.theta_quad = theta0
        self._block = d.block_samples
        self._next_due = (1 + d.staleness_blocks) * self._block  # applies_from of the next one
        self._pending: List[Compensation] = []
        self.demodulator = ConventionalDemodulator(d)
        self.conventional: Optional[Tuple[float, float]] = None
        #: with the drive loop: the regressor's (cos, sin) of the last sample, for the add-on
        self.regressor: Tuple[float, float] = (0.0, 0.0)
        self.k = 0
        self._finite = math.isfinite

    def coefficients(self) -> ControllerCoefficients:
        return self._c

    # -- compensation from the add-on -------------------------------------
    def offer_compensation(self, comp: Compensation) -> None:
        expected = self._next_due + len(self._pending) * self._block
        if comp.applies_from != expected:
            kind = 'duplicate or stale' if comp.applies_from < expected else 'gap:'
            raise ProtocolError(f'compensation for sample {comp.applies_from} received, expected '
                                f'{expected} ({kind} message: is a second add-on running on this '
                                'namespace?)')
        if not (self._finite(comp.rate_rad_s) and self._finite(comp.quadrature_rad_s)):
            raise InputError(f'non-finite compensation for sample {comp.applies_from}')
        self._pending.append(comp)

    def waiting_for_compensation(self, k: int) -> bool:
        """Tell whether sample k needs a compensation not yet arrived (the caller must wait)."""
        return self._addon and k >= self._next_due and not self._pending

    def step(self, k: int, y_meas_m: float, ref=None) -> Tuple[float, float]:
        """
        Force [N] to hold over sample k, and u_C [N], from the measurement of sample k.

        ``ref``: with the drive loop, the sample's drive reference (NCO cos,
        sin, amplitude [m]: :meth:`DriveController.reference`), from which
        f_hat, the demodulator's references and ``regressor`` are built.
        """
        if k != self.k:
            raise ProtocolError(f'controller got sample {k}, expected {self.k}'
                                + (' (duplicate)' if k < self.k else ' (gap)'))
        if not self._finite(y_meas_m):
            raise InputError(f'non-finite position at sample {k}: {y_meas_m}')
        c = self._c
        if self._addon and k >= self._next_due:
            if not self._pending:
                raise ProtocolError(f'sample {k} needs the compensation due at '
                                    f'{self._next_due}; not received')
            comp = self._pending.pop(0)
            self.theta_rate, self.theta_quad = theta_from_si(
                comp.rate_rad_s, comp.quadrature_rad_s, c.inv_w0, c.w0)
            self._next_due += self._block
        demod_ref = None
        if c.drive is None:
            p = k % self._n
            fr, fq = c.fhat_rate[p], c.fhat_quad[p]
        else:
            if ref is None:
                raise ProtocolError(f'sample {k}: the drive reference is missing (drive.enabled)')
            if not (self._finite(ref[0]) and self._finite(ref[1]) and self._finite(ref[2])):
                raise InputError(f'non-finite drive reference at sample {k}: {tuple(ref)}')
            rc, rs, dc, ds = drive_reference(ref[0], ref[1], ref[2], c.drive[2], c.drive[3])
            fr = phase_value(c.drive[0], rc, rs)
            fq = phase_value(c.drive[1], rc, rs)
            self.regressor = (rc, rs)
            demod_ref = (dc, ds)
        u, u_n, u_c_n = controller_output(
            self._comp.step(controller_input(y_meas_m, c.inv_q0)), self.theta_rate,
            self.theta_quad, fr, fq, c.force_unit)
        if self._limit:
            u, u_n = force_limit(u, c.force_limit, c.force_unit)
        self.conventional = self.demodulator.step(k, u, demod_ref)
        self.k = k + 1
        return u_n, u_c_n
