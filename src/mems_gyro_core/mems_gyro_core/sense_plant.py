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
The sense axis of the gyro as a step object: what the plant node runs, one sample at a time.

Exact zero-order-hold stepping of the sense mode under the held drive, and,
with a device (issue 10), the plant changing while it runs: temperature
perturbations at update instants, the drive carrier's noise, the ADC.
"""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np

from .block_types import DeviceCoefficients, PlantCoefficients
from .carrier import carrier_seed
from .design import LoopDesign
from .filters import SOSFilter
from .loop_errors import InputError, ProtocolError
from .loop_math import (adc_quantise, brownian_scale, carrier_inputs, carrier_phase, carrier_state,
                        drifted_cross_stiffness, forcing_response, horner2, perturbation_point,
                        plant_advance, plant_measurement, sense_mismatch, thermal_perturbation,
                        tuning_delta)
from .noise_source import NoiseSource
from .perturbation import N_PERTURBED
from .temperature import HeldTemperature, ProfileTemperature


class SensePlant:
    """
    Sense axis of the gyro, drive held at X sin(w_x t), exact ZOH stepping.

    With a device (issue 10) the plant also changes while it runs: at each
    update instant (every ``update_every`` samples from sample 0) the
    temperature perturbs the sense axis (:func:`loop_math.thermal_perturbation`)
    and the discretisation is evaluated from its polynomials
    (:mod:`mems_gyro_core.perturbation`); once per drive cycle (at phase 0)
    the drive carrier's noise is drawn from a generator of its own
    (:mod:`mems_gyro_core.carrier`); after either, the per-phase forcing
    tables are rebuilt from the 2x2 responses.  The ADC quantises the
    measurement.  With all of it off (set R1) none of this runs.
    """

    def __init__(self, design: LoopDesign):
        d = design
        s = d.scales
        pd = d.plant_d
        noise = bool(d.cfg.noise.enabled)
        dv = d.device
        dev = (device_coefficients(d) if dv is not None and (dv.rebuilds_tables
                                                             or dv.adc is not None) else None)
        self.design = d
        self._c = PlantCoefficients(
            ab=(pd.ad[0][0], pd.ad[0][1], pd.ad[1][0], pd.ad[1][1], pd.bd[0], pd.bd[1]),
            chol=pd.noise_chol,
            forcing=(1.0 / s.force_n, 1.0 / s.omega0_rad_s, d.plant.d_xy,
                     d.plant.drive_amplitude),
            w_xy=d.plant.omega_xy,
            drift_per_s=d.cfg.scenario.quadrature_drift_per_s,
            period_s=d.timebase.period_s,
            noise=noise,
            noise_std=pd.position_noise_std,
            q0=s.length_m,
            f_cos=pd.cos_forcing,
            f_sin=pd.sin_forcing,
            drive_position=d.drive_position,
            device=dev,
        )
        self._n = d.samples_per_cycle
        self._noise = NoiseSource(d.cfg.noise.seed) if noise else None
        self.k = 0
        self.y = 0.0
        self.v = 0.0
        self._w1 = self._w2 = 0.0
        self._measured = False
        self._finite = math.isfinite
        # the plant as it runs: the design's until a perturbation update or a drive cycle
        c = self._c
        self._ab, self._chol, self._forcing, self._w_xy = c.ab, c.chol, c.forcing, c.w_xy
        self._f_cos = list(c.f_cos)
        self._f_sin = list(c.f_sin)
        self._dev = dev
        # on-line mode tuning (issue 11): the tuner's voltage moves w_y^2 at update instants
        self.tuning = None
        if d.tuner is not None:
            from .tuning import TuningInput  # the tuner's module builds on this one
            self.tuning = TuningInput(d)
        self._tune_dk = 0.0 if d.tuner is None else tuning_delta(d.tuner.initial_voltage,
                                                                 d.tuner.plant_law)
        self.mismatch = d.plant.omega_y - 1.0
        #: the last tuning command applied and the sample it applied from (None before)
        self.applied = None
        if dev is not None:
            self.temperature = ProfileTemperature(dv.profile, d.timebase.period_s)
            self._k = list(dev.response)
            self._amp_t = 1.0
            self._phi = 0.0
            self._alpha = 0.0
            self._carrier_noise = (NoiseSource(carrier_seed(d.cfg.noise.seed)) if dev.carrier
                                   else None)
            self._flicker_phase = SOSFilter(dev.flicker)
            self._flicker_amplitude = SOSFilter(dev.flicker)

    def coefficients(self) -> PlantCoefficients:
        return self._c

    @property
    def tuning_delta_k(self) -> float:
        """Give the stiffness offset that the tuner's voltage holds now (0 without a tuner)."""
        return self._tune_dk

    def set_temperature(self, temp_degc: float) -> None:
        """Hold a live device temperature [degC] from now on: used at the next update instants."""
        dev = self._dev
        if dev is None or dev.update_every == 0:
            raise InputError('this plant has no temperature input (temperature.profile is off '
                             'and perturbation.enabled false)')
        lo, hi = dev.t_range
        if not (self._finite(temp_degc) and lo <= temp_degc <= hi):
            raise InputError(f'temperature {temp_degc} degC outside the operating range '
                             f'temperature.min_degc..max_degc = {lo}..{hi} degC')
        if isinstance(self.temperature, HeldTemperature):
            self.temperature.value = temp_degc
        else:
            self.temperature = HeldTemperature(temp_degc)

    def measure(self) -> Tuple[int, float, float]:
        """(k, drive x [m], measured sense y [m]) of the current sample."""
        if self._measured:
            raise ProtocolError(f'plant sample {self.k} measured twice')
        c = self._c
        n = 0.0
        if self._noise is not None:
            n, self._w1, self._w2 = self._noise.take3()
        y = plant_measurement(self.y, c.q0, c.noise, c.noise_std, n)
        dev = self._dev
        if dev is not None and dev.adc:
            inv_lsb, lsb, code_min, code_max = dev.adc_coef
            y = adc_quantise(y, inv_lsb, lsb, code_min, code_max)
        self._measured = True
        return self.k, c.drive_position[self.k % self._n] * c.q0, y

    def advance(self, force_n: float, rate_rad_s: float) -> None:
        """Hold ``force_n`` over sample k (rate held too) and move to k + 1."""
        if not self._measured:
            raise ProtocolError(f'plant sample {self.k} advanced before it was measured')
        if not (self._finite(force_n) and self._finite(rate_rad_s)):
            raise InputError(f'non-finite input at sample {self.k}: force {force_n}, '
                             f'rate {rate_rad_s}')
        c = self._c
        k = self.k
        p = k % self._n
        dev = self._dev
        if dev is not None:
            update = dev.update_every > 0 and k % dev.update_every == 0
            if self.tuning is not None:
                cmd = self.tuning.due(k)
                if cmd is not None:
                    self._tune_dk = tuning_delta(cmd.voltage, self.design.tuner.plant_law)
                    self.applied = (k, cmd)
                    update = True
            cycle = dev.carrier and p == 0
            if update:
                self._perturb(k)
            if cycle:
                self._carrier_cycle()
            if update or cycle:
                self._rebuild_tables()
        w_xy = self._w_xy
        if c.drift_per_s != 0.0:
            w_xy = drifted_cross_stiffness(w_xy, c.drift_per_s, k, c.period_s)
        self.y, self.v = plant_advance(self._ab, self._chol, self._forcing, w_xy, self.y, self.v,
                                       force_n, rate_rad_s, self._f_cos[p], self._f_sin[p],
                                       c.noise, self._w1, self._w2)
        self.k = k + 1
        self._measured = False

    # -- the device's update instants (issue 10) ----------------------------------
    def _perturb(self, k: int) -> None:
        """Perturb the sense axis to this update instant's temperature, from the polynomials."""
        dev = self._dev
        temp = self.temperature.temperature_degc(k)
        lo, hi = dev.t_range
        if not (self._finite(temp) and np.all(lo <= temp) and np.all(temp <= hi)):
            raise InputError(f'temperature {temp} degC at sample {k} outside the operating range '
                             f'temperature.min_degc..max_degc = {lo}..{hi} degC')
        delta_k, delta_d, w_xy, d_xy, amp, t_ratio = thermal_perturbation(temp, dev.thermal)
        if self.tuning is not None:
            delta_k = delta_k + self._tune_dk
            self.mismatch = sense_mismatch(dev.thermal[1] * dev.thermal[1], delta_k)
        u, v = perturbation_point(delta_k, delta_d, dev.inv_range[0], dev.inv_range[1])
        nk, nd = dev.deg
        nt = (nk + 1) * (nd + 1)
        co = [horner2(dev.poly, f * nt, nk, nd, u, v) for f in range(N_PERTURBED)]
        scale = brownian_scale(t_ratio, delta_d, dev.thermal[3])
        self._ab = tuple(co[0:6])
        self._k = co[6:14]
        self._chol = (co[14] * scale, co[15] * scale, co[16] * scale)
        f = self._forcing
        self._forcing = (f[0], f[1], d_xy, f[3])
        self._w_xy = w_xy
        self._amp_t = amp

    def _carrier_cycle(self) -> None:
        """Draw this drive cycle's carrier phase and amplitude noise."""
        w_phase, w_amplitude, w_drive = self._carrier_noise.take3()
        sp, sa, sd = self._dev.carrier_sig
        x_phase, x_amplitude, x_drive = carrier_inputs(w_phase, w_amplitude, w_drive, sp, sa, sd)
        self._phi = self._flicker_phase.step(x_phase)
        self._alpha = self._flicker_amplitude.step(x_amplitude) + x_drive

    def _rebuild_tables(self) -> None:
        """Rebuild the forcing tables from the 2x2 responses and the carrier's phase, amplitude."""
        dev = self._dev
        amp, cphi, sphi = carrier_state(self._amp_t, self._phi, self._alpha)
        k00, k01, k10, k11, s00, s01, s10, s11 = self._k
        for p, (cp, sp) in enumerate(zip(dev.phase_cos, dev.phase_sin)):
            c, s = carrier_phase(cp, sp, amp, cphi, sphi)
            self._f_cos[p] = forcing_response(k00, k01, k10, k11, c, s)
            self._f_sin[p] = forcing_response(s00, s01, s10, s11, c, s)


def device_coefficients(d: LoopDesign) -> DeviceCoefficients:
    """Give the device's numbers, as :class:`SensePlant` and the kernel step with them."""
    dv = d.device
    pd = d.plant_d
    poly = dv.polynomials
    car = dv.carrier
    return DeviceCoefficients(
        update_every=dv.update_every,
        poly=poly.coefficients if poly is not None else (),
        deg=(poly.deg_k, poly.deg_d) if poly is not None else (0, 0),
        inv_range=poly.inv_range if poly is not None else (0.0, 0.0),
        thermal=dv.thermal,
        carrier=car is not None,
        carrier_sig=car.sigmas if car is not None else (0.0, 0.0, 0.0),
        flicker=car.sections if car is not None else (),
        phase_cos=dv.phase_cos, phase_sin=dv.phase_sin,
        response=pd.cos_response[0] + pd.cos_response[1] + pd.sin_response[0] + pd.sin_response[1],
        adc=dv.adc is not None, adc_coef=dv.adc if dv.adc is not None else (0.0, 0.0, 0.0, 0.0),
        t_range=(dv.t_min_degc, dv.t_max_degc))
