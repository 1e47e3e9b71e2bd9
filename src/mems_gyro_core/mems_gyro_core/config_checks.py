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
The checks a configuration passes beyond each value's own type and range.

A value can be in range and the configuration still be wrong: a band-pass
wider than its centre, an output rate above the loop rate, a tuner that
needs perturbation polynomials that are off.  These cross-field checks,
with the refusal of unknown keys, are kept apart from the dataclasses so
that each rule and its message (tests match the texts) is found in one
place; :func:`mems_gyro_core.gyro_config.config_from_flat` runs them on
every configuration, however it was given.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Mapping, TYPE_CHECKING

from .param_schema import SCENARIO_COMPONENTS, SCHEMA, SCHEMA_BY_NAME
from .param_spec import check_value, ConfigError

if TYPE_CHECKING:
    from .gyro_config import GyroConfig

IGNORED_KEYS = frozenset({'use_sim_time', 'start_type_description_service'})


def checked_values(flat: Mapping[str, Any]) -> Dict[str, Any]:
    """Refuse unknown keys, then check every schema value (default if absent) by its spec."""
    unknown = sorted(k for k in flat if k not in SCHEMA_BY_NAME and k not in IGNORED_KEYS
                     and not k.startswith('qos_overrides.'))
    if unknown:
        hint = []
        for u in unknown:
            close = [n for n in SCHEMA_BY_NAME if n.split('.')[-1] == u.split('.')[-1]]
            hint.append(u + (f' (did you mean {close[0]}?)' if close else ''))
        raise ConfigError('unknown parameter(s): ' + ', '.join(hint))
    v: Dict[str, Any] = {}
    for spec in SCHEMA:
        raw = flat.get(spec.name, spec.default)
        v[spec.name] = check_value(spec, raw)
    return v


def check_config(cfg: GyroConfig) -> None:
    """Refuse a configuration whose values are each valid but do not fit together."""
    _check_consistency(cfg)
    _check_device(cfg)


def _check_device(cfg: GyroConfig) -> None:
    t = cfg.device.temperature
    if t.min_degc >= t.max_degc:
        raise ConfigError(f'temperature.min_degc = {t.min_degc} must be below '
                          f'temperature.max_degc = {t.max_degc}')
    if not t.min_degc <= t.reference_degc <= t.max_degc:
        raise ConfigError(f'temperature.reference_degc = {t.reference_degc} must lie in the '
                          f'operating range [{t.min_degc}, {t.max_degc}] degC')
    if t.profile == 'ramp' and t.ramp_end_s < t.ramp_start_s:
        raise ConfigError('temperature.ramp.end_s must not be before temperature.ramp.start_s')
    if cfg.sensor.temperature_topic and not cfg.device.updates:
        raise ConfigError('sensor.temperature_topic: the plant takes a temperature only with '
                          'temperature.profile (e.g. constant) or perturbation.enabled')
    if t.profile == 'csv' and not t.csv_path:
        raise ConfigError('temperature.csv.path: required when temperature.profile is "csv"')
    e = cfg.device.electronics
    if e.flicker and e.flicker_low_hz >= e.flicker_corner_hz:
        raise ConfigError(f'noise.flicker.low_hz = {e.flicker_low_hz} must be below '
                          f'noise.flicker.corner_hz = {e.flicker_corner_hz}')
    f0 = math.sqrt(cfg.gyro.drive_stiffness_n_per_m / cfg.gyro.mass_kg) / (2 * math.pi)
    if e.flicker and e.flicker_corner_hz > 0.05 * f0:
        raise ConfigError(f'noise.flicker.corner_hz = {e.flicker_corner_hz} must be below 5 % of '
                          f'the drive frequency ({0.05 * f0:.1f} Hz): the flicker is generated '
                          'once per drive cycle')


def _check_consistency(cfg: GyroConfig) -> None:
    c = cfg.controller
    if c.compensator == 'coefficients':
        if len(c.den_z) < 1 or c.den_z[0] != 1.0:
            raise ConfigError(
                'controller.den_z: the first coefficient must be 1.0 (monic denominator)')
        if len(c.num_z) > len(c.den_z):
            raise ConfigError(
                'controller.num_z: more coefficients than controller.den_z (C(z) must be proper)')
        if all(x == 0.0 for x in c.num_z):
            raise ConfigError(
                'controller.num_z: all zero; with compensator = coefficients give C(z)')
    elif c.velocity_gain_n_s_per_m <= 0.0:
        raise ConfigError(
            'controller.velocity_gain_n_s_per_m must be > 0 for the velocity_lead compensator')
    a = cfg.addon
    if a.bpf_order not in (2, 4):
        raise ConfigError(f'addon.bpf_order = {a.bpf_order}: allowed values 2 or 4')
    f0 = math.sqrt(cfg.gyro.drive_stiffness_n_per_m / cfg.gyro.mass_kg) / (2 * math.pi)
    fs = f0 * cfg.samples_per_cycle
    if a.bpf_bandwidth_hz >= a.bpf_center_ratio * f0:
        raise ConfigError(f'addon.bpf_bandwidth_hz = {a.bpf_bandwidth_hz} must be below the '
                          f'band-pass centre {a.bpf_center_ratio * f0:.1f} Hz')
    if cfg.demodulator.lpf_cutoff_hz >= f0:
        raise ConfigError(f'demodulator.lpf_cutoff_hz = {cfg.demodulator.lpf_cutoff_hz} must be '
                          f'below the drive frequency {f0:.1f} Hz (it must remove the 2 w_x '
                          'terms)')
    if cfg.output_rate_hz > fs:
        raise ConfigError(
            f'output_rate_hz = {cfg.output_rate_hz} exceeds the loop rate {fs:.1f} Hz')
    if cfg.imu_rate_hz > fs:
        raise ConfigError(f'imu.rate_hz = {cfg.imu_rate_hz} exceeds the loop rate {fs:.1f} Hz')
    if cfg.scenario.sample_rate_hz > fs:
        raise ConfigError(f'scenario.sample_rate_hz = {cfg.scenario.sample_rate_hz} exceeds the '
                          f'loop rate {fs:.1f} Hz')
    for comp in cfg.scenario.components:
        if comp not in SCENARIO_COMPONENTS:
            raise ConfigError(f'scenario.components: {comp!r} is not a profile; allowed: '
                              + ', '.join(SCENARIO_COMPONENTS))
    if len(set(cfg.scenario.components)) != len(cfg.scenario.components):
        raise ConfigError('scenario.components: each profile may appear once (they are summed)')
    if 'csv' in cfg.scenario.components and not cfg.scenario.csv_path:
        raise ConfigError('scenario.csv.path: required when scenario.components has "csv"')
    clock_s = cfg.clock_period_samples / fs
    if cfg.scenario.lead_s <= clock_s + 1.0 / cfg.scenario.sample_rate_hz:
        raise ConfigError(f'scenario.lead_s = {cfg.scenario.lead_s} must exceed one /clock period '
                          f'({clock_s:.3g} s) plus one scenario sample '
                          f'({1.0 / cfg.scenario.sample_rate_hz:.3g} s), '
                          'or the plant would wait for a rate the scenario may not yet publish')
    dr = cfg.drive
    if dr.enabled and dr.demod_lpf_hz >= f0 / 2.0:
        raise ConfigError(f'drive.demod_lpf_hz = {dr.demod_lpf_hz} must be below half the drive '
                          f'frequency {f0 / 2.0:.1f} Hz (it must remove the 2 w_x terms of the '
                          'I/Q mixer)')
    if dr.enabled and max(dr.pll_bandwidth_hz, dr.agc_bandwidth_hz) >= dr.demod_lpf_hz:
        raise ConfigError(f'drive.pll_bandwidth_hz and drive.agc_bandwidth_hz must be below '
                          f'drive.demod_lpf_hz = {dr.demod_lpf_hz} Hz (the I/Q low-pass is '
                          'inside both loops)')
    e = cfg.device.electronics
    if dr.enabled and (cfg.device.updates or e.carrier_noise or e.adc_bits > 0
                       or e.max_force_n > 0.0):
        raise ConfigError('drive.enabled with the device of issue 10 (perturbation.*, '
                          'temperature.*, noise.flicker.*, noise.drive_amplitude_per_rthz, adc.*, '
                          'actuator.max_force_n): the simulated drive axis replaces the ideal '
                          'drive those act on; turn them off or use the ideal drive')
    _check_tuner(cfg)
    if cfg.scenario.ramp_end_s < cfg.scenario.ramp_start_s:
        raise ConfigError('scenario.ramp.end_s must not be before scenario.ramp.start_s')
    _check_sensor(cfg)


_ARRAY_LENGTHS = {'imu.mounting_rpy_rad': 3, 'imu.misalignment_rad': 6,
                  'triad.mode_mismatch_offset': 3, 'triad.cross_stiffness_scale': 3,
                  'triad.quality_factor_scale': 3, 'triad.cross_damping_offset': 3}


def _check_sensor(cfg: GyroConfig) -> None:
    """Check the live sensor's parameters: array lengths, small angles, a rate it can give."""
    for name, n in _ARRAY_LENGTHS.items():
        sect, key = name.split('.')
        value = getattr(getattr(cfg, sect), key)
        if len(value) != n:
            raise ConfigError(f'{name}: expected {n} values, got {len(value)}')
    if cfg.sensor.axes == 2:
        raise ConfigError('sensor.axes = 2: allowed values 1 (a z-axis gyro) or 3 (a triad)')
    if any(abs(m) > 0.1 for m in cfg.imu.misalignment_rad):
        raise ConfigError('imu.misalignment_rad: each angle must be within +/-0.1 rad '
                          '(small misalignment of a sensed axis)')
    if any(x <= 0.0 for x in cfg.triad.cross_stiffness_scale + cfg.triad.quality_factor_scale):
        raise ConfigError('triad.cross_stiffness_scale and triad.quality_factor_scale must be > 0')
    if cfg.imu.rate_hz > cfg.output_rate_hz:
        raise ConfigError(f'imu.rate_hz = {cfg.imu.rate_hz} exceeds output_rate_hz = '
                          f"{cfg.output_rate_hz} (the estimate topics' rate)")


def _check_tuner(cfg: GyroConfig) -> None:
    t = cfg.tuner
    if not t.enabled:
        return
    if t.bpf_order not in (2, 4):
        raise ConfigError(f'tuner.bpf_order = {t.bpf_order}: allowed values 2 or 4')
    if not t.voltage_min_v <= t.initial_voltage_v <= t.voltage_max_v:
        raise ConfigError(f'tuner.initial_voltage_v = {t.initial_voltage_v} must lie in '
                          f'[tuner.voltage_min_v, tuner.voltage_max_v] = '
                          f'[{t.voltage_min_v}, {t.voltage_max_v}] V')
    if t.settle_blocks >= t.window_blocks:
        raise ConfigError(f'tuner.settle_blocks = {t.settle_blocks} must be below '
                          f'tuner.window_blocks = {t.window_blocks} (nothing left to measure)')
    if t.settle_blocks < cfg.addon.staleness_blocks:
        raise ConfigError(f'tuner.settle_blocks = {t.settle_blocks} must cover '
                          f'addon.staleness_blocks = {cfg.addon.staleness_blocks} (a command '
                          'applies that many blocks after the half-period it was computed for)')
    k = cfg.gyro.drive_stiffness_n_per_m
    lo = (1.0 + cfg.gyro.mode_mismatch) ** 2 * k - t.softening_n_per_m_per_v2 * (
        t.voltage_max_v ** 2 - t.bias_voltage_v ** 2)
    if lo <= 0.0:
        raise ConfigError(f'tuner.voltage_max_v = {t.voltage_max_v} V softens the sense spring to '
                          f'{lo:.4g} N/m <= 0 (pull-in): lower it or '
                          'tuner.softening_n_per_m_per_v2')
    if not cfg.addon.enabled:
        raise ConfigError('tuner.enabled needs addon.enabled: the tuner measures u_C after the '
                          'add-on has taken the Coriolis and quadrature forces out of it')
    if not cfg.device.perturbation.enabled:
        raise ConfigError('tuner.enabled needs perturbation.enabled: true (the plant changes its '
                          'sense stiffness through the perturbation polynomials)')
    kappa_k = t.softening_n_per_m_per_v2 / cfg.gyro.drive_stiffness_n_per_m
    reach = kappa_k * max(t.voltage_max_v ** 2 - t.bias_voltage_v ** 2,
                          t.bias_voltage_v ** 2 - t.voltage_min_v ** 2)
    need = reach / (1.0 + cfg.gyro.mode_mismatch) ** 2
    if cfg.device.perturbation.stiffness_range < need:
        raise ConfigError('perturbation.stiffness_range = '
                          f'{cfg.device.perturbation.stiffness_range} '
                          f'does not cover the tuning range: the voltages tuner.voltage_min_v .. '
                          f'voltage_max_v move w_y^2 by up to {need:.4g} of itself')
    if cfg.drive.enabled:
        raise ConfigError('tuner.enabled with drive.enabled: the coupled plant has no '
                          'perturbation polynomials yet; tune with the ideal drive')
