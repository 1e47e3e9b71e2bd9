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
The typed configuration the engine, the kernel and the nodes consume.

Frozen dataclasses, one per section of the schema, in SI units, and
:func:`config_from_flat`, which fills them from flat ``{dotted.name: value}``
parameters.  The mapping from dotted names to fields lives beside the
fields it fills, so a renamed field and its parameter change together;
what is checked lives in :mod:`mems_gyro_core.config_checks` and what is
allowed in :mod:`mems_gyro_core.param_schema`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Tuple

from .config_checks import check_config, checked_values
from .param_schema import SCENARIO_COMPONENTS, SCHEMA_BY_NAME


@dataclass(frozen=True)
class GyroParams:
    mass_kg: float
    drive_stiffness_n_per_m: float
    mode_mismatch: float
    sense_quality_factor: float
    drive_quality_factor: float
    cross_stiffness_n_per_m: float
    cross_damping_n_s_per_m: float
    drive_amplitude_m: float
    length_scale_m: float


@dataclass(frozen=True)
class NoiseParams:
    enabled: bool
    temperature_k: float
    position_m_per_rthz: float
    seed: int


@dataclass(frozen=True)
class ControllerParams:
    compensator: str
    velocity_gain_n_s_per_m: float
    velocity_corner_hz: float
    discretization: str
    num_z: Tuple[float, ...]
    den_z: Tuple[float, ...]
    nominal_mode_mismatch: float


@dataclass(frozen=True)
class AddonParams:
    enabled: bool
    bpf_center_ratio: float
    bpf_bandwidth_hz: float
    bpf_order: int
    rate_bandwidth_hz: float
    quadrature_bandwidth_hz: float
    hold_compensated_regressor: bool
    compensate_psi: bool
    block_samples: int
    staleness_blocks: int
    initial_rate_rad_s: float
    initial_quadrature_rad_s: float


@dataclass(frozen=True)
class DriveParams:
    enabled: bool
    position_noise_m_per_rthz: float
    force_noise_n_per_rthz: float
    nco_center_ratio: float
    pll_bandwidth_hz: float
    pll_damping: float
    agc_bandwidth_hz: float
    agc_damping: float
    demod_lpf_hz: float
    demod_lpf_order: int
    max_force_ratio: float


@dataclass(frozen=True)
class TunerParams:
    enabled: bool
    bias_voltage_v: float
    softening_n_per_m_per_v2: float
    voltage_min_v: float
    voltage_max_v: float
    initial_voltage_v: float
    bpf_bandwidth_hz: float
    bpf_order: int
    window_blocks: int
    settle_blocks: int
    dither_ratio: float
    gain: float
    max_boost: int
    max_step_ratio: float


@dataclass(frozen=True)
class DemodulatorParams:
    lpf_cutoff_hz: float
    lpf_order: int
    compensate_loop_phase: bool


@dataclass(frozen=True)
class ScenarioParams:
    components: Tuple[str, ...]
    sample_rate_hz: float
    lead_s: float
    constant_rate_rad_s: float
    step_rate_rad_s: float
    step_time_s: float
    sine_amplitude_rad_s: float
    sine_frequency_hz: float
    sine_phase_rad: float
    chirp_amplitude_rad_s: float
    chirp_start_hz: float
    chirp_end_hz: float
    chirp_duration_s: float
    ramp_slope_rad_s2: float
    ramp_start_s: float
    ramp_end_s: float
    csv_path: str
    csv_interpolation: str
    quadrature_drift_per_s: float


@dataclass(frozen=True)
class SensorParams:
    """gyro_sensor: its motion input, time and diagnostics."""

    source: str
    topic: str
    temperature_topic: str
    interpolation: str
    input_frame_id: str
    input_timeout_s: float
    future_tolerance_s: float
    axes: int
    duration_s: float
    real_time_factor: float
    update_period_s: float
    max_chunk_s: float
    kernel_cpu: int
    diagnostics_period_s: float
    settle_time_s: float


@dataclass(frozen=True)
class ImuParams:
    """imu/data_raw (REP-145) and how the gyros are mounted in its frame."""

    rate_hz: float
    frame_id: str
    unmeasured_axis_variance: float
    mounting_rpy_rad: Tuple[float, ...]
    misalignment_rad: Tuple[float, ...]


@dataclass(frozen=True)
class TriadParams:
    """Per-axis fabrication imperfections of a three-axis gyro_sensor."""

    seed: int
    mode_mismatch_std: float
    cross_stiffness_rel_std: float
    quality_factor_rel_std: float
    cross_damping_std: float
    mode_mismatch_offset: Tuple[float, ...]
    cross_stiffness_scale: Tuple[float, ...]
    quality_factor_scale: Tuple[float, ...]
    cross_damping_offset: Tuple[float, ...]


@dataclass(frozen=True)
class TempcoParams:
    """Temperature coefficients of the gyro, relative per kelvin (``gyro.tc_*``)."""

    drive_frequency_per_k: float
    sense_frequency_per_k: float
    quality_factor_per_k: float
    cross_stiffness_per_k: float
    cross_damping_per_k: float
    drive_amplitude_per_k: float


@dataclass(frozen=True)
class TemperatureParams:
    """The device temperature input (``temperature.*``)."""

    profile: str
    reference_degc: float
    min_degc: float
    max_degc: float
    constant_degc: float
    ramp_start_degc: float
    ramp_end_degc: float
    ramp_start_s: float
    ramp_end_s: float
    soak_points_degc: Tuple[float, ...]
    soak_dwell_s: float
    soak_transition_s: float
    csv_path: str


@dataclass(frozen=True)
class PerturbationParams:
    """Plant-perturbation updates and the range of their polynomials (``perturbation.*``)."""

    enabled: bool
    update_period_s: float
    stiffness_range: float
    damping_range: float


@dataclass(frozen=True)
class ElectronicsParams:
    """Noise and limits of the electronics (noise.flicker.*, noise.drive_*, adc.*, actuator.*)."""

    flicker_phase_rad_per_rthz: float
    flicker_amplitude_per_rthz: float
    flicker_corner_hz: float
    flicker_low_hz: float
    drive_amplitude_per_rthz: float
    adc_bits: int
    adc_full_scale_m: float
    max_force_n: float

    @property
    def flicker(self) -> bool:
        """Any pick-off flicker noise (phase or amplitude)."""
        return self.flicker_phase_rad_per_rthz > 0.0 or self.flicker_amplitude_per_rthz > 0.0

    @property
    def carrier_noise(self) -> bool:
        """Any noise of the drive carrier (drawn once per drive cycle)."""
        return self.flicker or self.drive_amplitude_per_rthz > 0.0


@dataclass(frozen=True)
class DeviceParams:
    """What makes R1 a device with a datasheet (issue 10); every part off by default."""

    tempco: TempcoParams
    temperature: TemperatureParams
    perturbation: PerturbationParams
    electronics: ElectronicsParams

    @property
    def updates(self) -> bool:
        """Whether the plant is perturbed at update instants."""
        return self.perturbation.enabled or self.temperature.profile != 'off'


@dataclass(frozen=True)
class GyroConfig:
    """Every parameter of one gyro configuration, validated, in SI units."""

    gyro: GyroParams
    noise: NoiseParams
    samples_per_cycle: int
    controller: ControllerParams
    addon: AddonParams
    demodulator: DemodulatorParams
    scenario: ScenarioParams
    output_rate_hz: float
    duration_s: float
    clock_period_samples: int
    publish_clock: bool
    loop_timeout_s: float
    startup_timeout_s: float
    wait_for_observers: int
    frame_id: str
    cpu: int
    sensor: SensorParams
    imu: ImuParams
    triad: TriadParams
    intra_process: bool = True
    imu_rate_hz: float = 200.0
    drive: Optional[DriveParams] = None
    tuner: Optional[TunerParams] = None
    device: Optional[DeviceParams] = None
    source: str = ''
    flat: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def with_values(self, values: Mapping[str, Any]) -> 'GyroConfig':
        """Return this configuration with ``values`` changed, validated as a new one."""
        flat = dict(self.flat)
        flat.update(values)
        return config_from_flat(flat, source=self.source)


def config_from_flat(flat: Mapping[str, Any], source: str = '') -> GyroConfig:
    """Validate a flat parameter mapping and build the typed configuration."""
    v = checked_values(flat)

    def sect(prefix: str, cls, rename: Optional[Dict[str, str]] = None):
        kwargs = {}
        for fname in cls.__dataclass_fields__:
            key = (rename or {}).get(fname, f'{prefix}.{fname}')
            kwargs[fname] = v[key]
        return cls(**kwargs)

    scenario_keys = {f: 'scenario.' + f.replace('_', '.', 1)
                     if f.split('_')[0] in SCENARIO_COMPONENTS
                     else 'scenario.' + f for f in ScenarioParams.__dataclass_fields__}
    cfg = GyroConfig(
        gyro=sect('gyro', GyroParams),
        noise=sect('noise', NoiseParams),
        samples_per_cycle=v['loop.samples_per_cycle'],
        controller=sect('controller', ControllerParams),
        addon=sect('addon', AddonParams),
        demodulator=sect('demodulator', DemodulatorParams),
        scenario=sect('scenario', ScenarioParams, scenario_keys),
        output_rate_hz=v['output_rate_hz'],
        duration_s=v['duration_s'],
        clock_period_samples=v['clock_period_samples'],
        publish_clock=v['publish_clock'],
        loop_timeout_s=v['loop_timeout_s'],
        startup_timeout_s=v['startup_timeout_s'],
        wait_for_observers=v['wait_for_observers'],
        frame_id=v['frame_id'],
        cpu=v['cpu'],
        sensor=sect('sensor', SensorParams),
        imu=sect('imu', ImuParams),
        triad=sect('triad', TriadParams),
        intra_process=v['intra_process'],
        imu_rate_hz=v['imu.rate_hz'],
        drive=sect('drive', DriveParams),
        tuner=sect('tuner', TunerParams),
        device=_device_of(v),
        source=source,
        flat={k: flat[k] for k in flat if k in SCHEMA_BY_NAME},
    )
    check_config(cfg)
    return cfg


def _device_of(v: Mapping[str, Any]) -> DeviceParams:
    def sect(cls, key_of):
        return cls(**{f: v[key_of(f)] for f in cls.__dataclass_fields__})

    def temperature_key(f: str) -> str:
        head, _, rest = f.partition('_')
        if head in ('ramp', 'soak', 'csv'):
            return f'temperature.{head}.{rest}'
        return f'temperature.{f}'

    def electronics_key(f: str) -> str:
        if f.startswith('flicker_'):
            return 'noise.flicker.' + f[len('flicker_'):]
        if f.startswith('adc_'):
            return 'adc.' + f[len('adc_'):]
        if f == 'max_force_n':
            return 'actuator.max_force_n'
        return 'noise.' + f
    return DeviceParams(
        tempco=sect(TempcoParams, lambda f: 'gyro.tc_' + f),
        temperature=sect(TemperatureParams, temperature_key),
        perturbation=sect(PerturbationParams, lambda f: 'perturbation.' + f),
        electronics=sect(ElectronicsParams, electronics_key))
