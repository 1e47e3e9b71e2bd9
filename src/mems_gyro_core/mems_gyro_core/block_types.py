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
The numbers the step objects hand on: their coefficients, and the add-on's compensation.

``coefficients()`` of each step object returns one of these tuples, which
the compiled kernel's arrays are packed from (:mod:`mems_gyro_core.lane_arrays`);
:class:`Compensation` is what the add-on sends the force-balance controller.
Kept apart from the step objects so that each block's module and the kernel
side import the types without importing one another.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Optional, Tuple

from .filters import Section


class PlantCoefficients(NamedTuple):
    """What :class:`SensePlant` steps with (see :func:`loop_math.plant_advance`)."""

    ab: Tuple[float, float, float, float, float, float]
    chol: Tuple[float, float, float]
    forcing: Tuple[float, float, float, float]     # 1 / force unit, 1 / w0, d_xy, X
    w_xy: float
    drift_per_s: float
    period_s: float
    noise: bool
    noise_std: float                               # position pick-off, per sample
    q0: float
    f_cos: Tuple[Tuple[float, float], ...]         # by drive phase
    f_sin: Tuple[Tuple[float, float], ...]
    drive_position: Tuple[float, ...]              # X sin(2 pi p / N), nondimensional
    device: 'DeviceCoefficients' = None            # perturbations, carrier noise, ADC (issue 10)


class DeviceCoefficients(NamedTuple):
    """What :class:`SensePlant`'s update instants, drive cycles and ADC step with (issue 10)."""

    update_every: int                              # loop samples between updates, 0: none
    poly: Tuple[float, ...]                        # the discretisation polynomials
    deg: Tuple[int, int]                           # their degrees in (u, v)
    inv_range: Tuple[float, float]                 # 1 / range of (delta_k, delta_d)
    thermal: Tuple[float, ...]                     # loop_math.thermal_perturbation's th
    carrier: bool                                  # drive-carrier noise, once per drive cycle
    carrier_sig: Tuple[float, float, float]        # per-cycle std of its three white inputs
    flicker: Tuple[Section, ...]                   # 1/f generator (first-order sections)
    phase_cos: Tuple[float, ...]                   # cos, sin of 2 pi p / N
    phase_sin: Tuple[float, ...]
    response: Tuple[float, ...]                    # Kc, Ks row by row, unperturbed
    adc: bool
    adc_coef: Tuple[float, float, float, float]    # 1 / lsb, lsb [m], lowest and highest code
    t_range: Tuple[float, float]                   # operating range [degC]


class ControllerCoefficients(NamedTuple):
    """What :class:`ForceBalanceController` steps with."""

    compensator: Tuple[Section, ...]
    inv_q0: float
    force_unit: float
    fhat_rate: Tuple[float, ...]                   # by drive phase
    fhat_quad: Tuple[float, ...]
    inv_w0: float
    w0: float
    addon: bool
    block: int
    staleness: int
    theta0: Tuple[float, float]                    # theta_hat before the first compensation
    force_limit: float = 0.0                       # actuator saturation |u|, 0: none (issue 10)
    # with the drive loop: f_hat's (alpha, beta) pairs on the NCO phase, 1 / X [1/m], floor
    drive: Optional[Tuple[Tuple[float, float], Tuple[float, float], float, float]] = None


class DemodulatorCoefficients(NamedTuple):
    """What :class:`ConventionalDemodulator` steps with."""

    lowpass: Tuple[Section, ...]
    demod_rate: Tuple[float, ...]                  # by drive phase
    demod_quad: Tuple[float, ...]
    w0: float
    half_w0: float
    drive: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None  # (alpha, beta) pairs


class AddonCoefficients(NamedTuple):
    """What :class:`AdaptiveAddon` steps with."""

    bandpass: Tuple[Section, ...]
    inv_force: float
    law_rate: Tuple[float, ...]                    # by drive phase
    law_quad: Tuple[float, ...]
    w0: float
    half_w0: float
    block: int
    staleness: int
    initial: Tuple[float, float]                   # (rate, quadrature), nondimensional
    drive: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None  # law's pairs


# ---------------------------------------------------------------------------
# what the add-on hands the controller
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Compensation:
    """theta_hat for f_hat, and the first sample it applies to (SI)."""

    applies_from: int
    rate_rad_s: float
    quadrature_rad_s: float  # quadrature as an equivalent rate
