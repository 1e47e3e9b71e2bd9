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
The gyro's parameter table: every name, type, default, range, unit and meaning.

One table, read by everything that names a parameter: each ROS node
declares exactly these (``mems_gyro_nodes.ros_params``), the config
builder (:mod:`mems_gyro_core.gyro_config`) reads them into the typed
configuration, unknown keys are refused against it, and the README's
parameter table is :func:`schema_markdown` of it (a test keeps them equal).
Adding a parameter starts with one row here.  Values are SI.
"""

from typing import Dict, Tuple

from .param_spec import ParamSpec


def _d(name, default, desc, low=None, high=None, unit=''):
    return ParamSpec(name, 'double', float(default), desc, low, high, None, unit)


def _i(name, default, desc, low=None, high=None):
    return ParamSpec(name, 'integer', int(default), desc, low, high)


def _b(name, default, desc):
    return ParamSpec(name, 'bool', bool(default), desc)


def _s(name, default, desc, choices=None):
    return ParamSpec(name, 'string', default, desc, None, None, choices)


SCENARIO_COMPONENTS = ('constant', 'step', 'sine', 'chirp', 'ramp', 'csv')

# ---- the live sensor (gyro_sensor), imu/data_raw, the triad ------------------
MOTION_SOURCES = ('scenario', 'twist', 'imu', 'odometry', 'vector3')


def _a(name, default, desc, unit=''):
    return ParamSpec(name, 'double_array', [float(x) for x in default], desc, unit=unit)


SENSOR_SCHEMA: Tuple[ParamSpec, ...] = (
    _s('sensor.source', 'scenario',
       'gyro_sensor motion input: scenario (the scenario.* profiles, no topic), twist '
       '(geometry_msgs/TwistStamped twist.angular), imu (sensor_msgs/Imu angular_velocity), '
       'odometry (nav_msgs/Odometry twist.twist.angular, child frame) or vector3 '
       '(geometry_msgs/Vector3Stamped vector)', MOTION_SOURCES),
    _s('sensor.topic', '',
       "topic of the motion input; '' takes the source's default (twist, imu_ideal/data, odom, "
       'rate_input)'),
    _s('sensor.temperature_topic', '',
       'sensor_msgs/Temperature input of the device temperature [degC], held by stamp (needs '
       'temperature.profile or perturbation.enabled; until its first message the profile '
       "holds); '' : none"),
    _s('sensor.interpolation', 'hold',
       'the angular velocity between input stamps: hold (each sample until the next) or linear',
       ('hold', 'linear')),
    _s('sensor.input_frame_id', '',
       "accept only input messages in this frame (Odometry: child_frame_id); '' accepts any"),
    _d('sensor.input_timeout_s', 0.1,
       'when the input lags the clock by more than this, its last value is held and the loop '
       'goes on (diagnostics WARN); samples that then arrive for the held span are late',
       0.0, 1e6, 's'),
    _d('sensor.future_tolerance_s', 0.1,
       'input samples stamped further than this ahead of the clock are rejected', 0.0, 1e6, 's'),
    _i('sensor.axes', 1, 'gyros: 1 (the z axis of imu.frame_id) or 3 (a triad along x, y, z)',
       1, 3),
    _d('sensor.duration_s', 0.0,
       'simulated time after which gyro_sensor exits 0; 0 runs until shut down', 0.0, 1e9, 's'),
    _d('sensor.real_time_factor', 1.0,
       'wall-clock mode with the scenario source: simulated seconds per wall second to aim at',
       1e-3, 1e6),
    _d('sensor.update_period_s', 0.01,
       'wall-clock mode: how often the node advances the loop to the present', 1e-4, 10.0, 's'),
    _d('sensor.max_chunk_s', 0.2,
       'most simulated time per kernel call: each call costs a hand-over between the kernel '
       'thread and the publisher, so longer calls leave the kernel idle less; it bounds how long '
       'a chunk keeps callbacks and diagnostics waiting', 1e-5, 100.0, 's'),
    _i('sensor.kernel_cpu', -1,
       "gyro_sensor: pin the thread that runs the compiled loop to this CPU core; the node's "
       'ROS work (publishing, callbacks, DDS) runs beside it on the cores of the process '
       '(MEMS_GYRO_CPUS); -1: no pinning of its own', -1, 1023),
    _d('sensor.diagnostics_period_s', 1.0, 'period of /diagnostics (wall time)', 0.01, 3600.0,
       's'),
    _d('sensor.settle_time_s', 0.0,
       'simulated time after which the estimates count as settled; 0: eight time constants of '
       'the slower adaptive estimate (analysis)', 0.0, 1e6, 's'),
    _d('imu.rate_hz', 200.0,
       'rate of imu/data_raw (each message the mean over its interval); at most output_rate_hz',
       1e-3, 1e9, 'Hz'),
    _s('imu.frame_id', 'imu_link', 'frame_id of imu/data_raw (REP-145 sensor frame)'),
    _d('imu.unmeasured_axis_variance', 1.0e6,
       'single-axis gyro: angular_velocity_covariance of x and y, whose values are reported as 0 '
       '(a variance no filter learns from)', 0.0, 1e12, '(rad/s)^2'),
    _a('imu.mounting_rpy_rad', [0.0, 0.0, 0.0],
       'orientation of imu.frame_id in the motion input frame (roll, pitch, yaw)', 'rad'),
    _a('imu.misalignment_rad', [0.0] * 6,
       'sensed-axis misalignment [m_xy, m_xz, m_yx, m_yz, m_zx, m_zy]: axis x senses the unit '
       'vector of (1, m_xy, m_xz), y of (m_yx, 1, m_yz), z of (m_zx, m_zy, 1)', 'rad'),
    _i('triad.seed', 0, 'seed of the per-axis imperfection draws', 0, 2 ** 63 - 1),
    _d('triad.mode_mismatch_std', 0.0, 'per-axis mode mismatch ~ gyro.mode_mismatch + N(0, std)',
       0.0, 0.1),
    _d('triad.cross_stiffness_rel_std', 0.0,
       'per-axis k_xy ~ gyro.cross_stiffness_n_per_m (1 + N(0, std))', 0.0, 10.0),
    _d('triad.quality_factor_rel_std', 0.0,
       'per-axis Q_y ~ gyro.sense_quality_factor max(0.05, 1 + N(0, std))', 0.0, 10.0),
    _d('triad.cross_damping_std', 0.0,
       'per-axis d_xy ~ gyro.cross_damping_n_s_per_m + N(0, std)', 0.0, 1.0, 'N s/m'),
    _a('triad.mode_mismatch_offset', [0.0] * 3, 'per-axis (x, y, z) mode mismatch added'),
    _a('triad.cross_stiffness_scale', [1.0] * 3, 'per-axis (x, y, z) factor on k_xy'),
    _a('triad.quality_factor_scale', [1.0] * 3, 'per-axis (x, y, z) factor on Q_y'),
    _a('triad.cross_damping_offset', [0.0] * 3, 'per-axis (x, y, z) d_xy added', 'N s/m'),
)

SCHEMA: Tuple[ParamSpec, ...] = (
    # ---- the gyro (Table I) -------------------------------------------------
    _d('gyro.mass_kg', 0.57e-8, 'proof mass m', 1e-15, 1e-3, 'kg'),
    _d('gyro.drive_stiffness_n_per_m', 80.98,
       'drive-axis stiffness k_xx; sets w0 = sqrt(k_xx/m), the drive frequency', 1e-9, 1e9, 'N/m'),
    _d('gyro.mode_mismatch', 0.0,
       'actual sense/drive frequency mismatch w_y/w_x - 1 (unknown to the controller)', -0.2, 0.2),
    _d('gyro.sense_quality_factor', 15837.0, 'sense-axis quality factor Q_y (sets d_yy)', 1.0,
       1e8),
    _d('gyro.drive_quality_factor', 1584.0,
       'drive-axis Q_x (sets d_xx): simulated with drive.enabled, else reported only', 1.0, 1e8),
    _d('gyro.cross_stiffness_n_per_m', 0.08098,
       'cross stiffness k_xy (quadrature); w_xy = k_xy/k_xx', -1e6, 1e6, 'N/m'),
    _d('gyro.cross_damping_n_s_per_m', 0.0,
       'cross damping d_xy: a zero-rate output indistinguishable from rate', -1.0, 1.0, 'N s/m'),
    _d('gyro.drive_amplitude_m', 1.0e-6, 'drive amplitude X of x = X sin(w_x t)', 1e-12, 1e-3,
       'm'),
    _d('gyro.length_scale_m', 1.0e-6, 'reference length q0 of the nondimensionalisation', 1e-12,
       1.0, 'm'),
    # ---- noise ----------------------------------------------------------------
    _b('noise.enabled', True, 'add Brownian force noise and position-sensing noise'),
    _d('noise.temperature_k', 300.0, 'temperature of the Brownian force noise 4 k_B T d_yy', 0.0,
       1e4, 'K'),
    _d('noise.position_m_per_rthz', 1.1118e-12,
       'one-sided position-sensing noise density', 0.0, 1e-3, 'm/sqrt(Hz)'),
    _i('noise.seed', 1, 'seed of the noise generator (same seed, same run, bit for bit)', 0,
       2 ** 63 - 1),
    # ---- a real device (issue 10): temperature, pick-off flicker, ADC, actuator; all off ------
    _d('gyro.tc_drive_frequency_per_k', 0.0,
       'relative change of the drive natural frequency per kelvin; the drive sets w0 and the loop '
       'clock (PLL), so it acts as the opposite change of the mismatch w_y/w_x', -0.01, 0.01,
       '1/K'),
    _d('gyro.tc_sense_frequency_per_k', 0.0,
       'relative change of the sense natural frequency per kelvin (through delta_k)', -0.01, 0.01,
       '1/K'),
    _d('gyro.tc_quality_factor_per_k', 0.0, 'relative change of Q_y per kelvin (through delta_d)',
       -0.01, 0.01, '1/K'),
    _d('gyro.tc_cross_stiffness_per_k', 0.0, 'relative change of k_xy (quadrature) per kelvin',
       -0.1, 0.1, '1/K'),
    _d('gyro.tc_cross_damping_per_k', 0.0, 'relative change of d_xy (zero-rate output) per kelvin',
       -0.1, 0.1, '1/K'),
    _d('gyro.tc_drive_amplitude_per_k', 0.0,
       'relative change of the drive amplitude X per kelvin (AGC reference drift: the scale '
       'factor follows it)', -0.01, 0.01, '1/K'),
    _s('temperature.profile', 'off',
       'device temperature: off (none, the gyro.* values hold), constant, ramp, soak (a hold at '
       'each of soak.points_degc) or csv', ('off', 'constant', 'ramp', 'soak', 'csv')),
    _d('temperature.reference_degc', 25.0,
       'temperature at which the gyro.* values hold; the tc_* are per kelvin from it', -273.0,
       1000.0, 'degC'),
    _d('temperature.min_degc', -40.0,
       'operating range, low end: the perturbation polynomials cover it, a colder input is '
       'refused', -273.0, 1000.0, 'degC'),
    _d('temperature.max_degc', 85.0, 'operating range, high end', -273.0, 1000.0, 'degC'),
    _d('temperature.constant_degc', 25.0, 'temperature of the constant profile', -273.0, 1000.0,
       'degC'),
    _d('temperature.ramp.start_degc', -40.0, 'ramp: temperature until start_s', -273.0, 1000.0,
       'degC'),
    _d('temperature.ramp.end_degc', 85.0, 'ramp: temperature from end_s', -273.0, 1000.0, 'degC'),
    _d('temperature.ramp.start_s', 0.0, 'ramp start', 0.0, 1e9, 's'),
    _d('temperature.ramp.end_s', 1.0, 'ramp end', 0.0, 1e9, 's'),
    ParamSpec('temperature.soak.points_degc', 'double_array', [-40.0, 25.0, 85.0],
              'soak: the temperatures held in turn', unit='degC'),
    _d('temperature.soak.dwell_s', 1.0, 'soak: hold at each point', 0.0, 1e9, 's'),
    _d('temperature.soak.transition_s', 0.5, 'soak: linear change between points', 0.0, 1e9, 's'),
    _s('temperature.csv.path', '',
       'CSV of time_s,temperature_degc rows (header optional; linear between rows, held outside); '
       'relative to the params file'),
    _b('perturbation.enabled', False,
       'update the sense-axis discretisation at update instants even without a temperature input '
       '(a zero perturbation gives the unperturbed numbers bit for bit)'),
    _d('perturbation.update_period_s', 0.001,
       'time between plant-perturbation updates (temperature); rounded to a whole number of '
       'add-on blocks, at least one', 1e-9, 1e6, 's'),
    _d('perturbation.stiffness_range', 0.02,
       'largest |delta_k| / w_y^2 the discretisation polynomials cover (delta_k: change of w_y^2)',
       1e-9, 0.5),
    _d('perturbation.damping_range', 0.5,
       'largest |delta_d| / (w_y/Q_y) the discretisation polynomials cover (delta_d: change of '
       'w_y/Q_y)', 1e-9, 0.95),
    _d('noise.flicker.phase_rad_per_rthz', 0.0,
       'drive pick-off carrier path: white phase-noise density above the 1/f corner (0: off); '
       'below it the density rises as sqrt(corner/f): bias instability', 0.0, 1.0,
       'rad/sqrt(Hz)'),
    _d('noise.flicker.amplitude_per_rthz', 0.0,
       'drive pick-off carrier path: white relative amplitude-noise density above the corner, 1/f '
       'below (0: off): scale-factor instability', 0.0, 1.0, '1/sqrt(Hz)'),
    _d('noise.flicker.corner_hz', 1.0, '1/f corner of the pick-off flicker noise', 1e-9, 1e9,
       'Hz'),
    _d('noise.flicker.low_hz', 1e-3,
       'below it the 1/f noise flattens (lowest pole of its generator)', 1e-12, 1e9, 'Hz'),
    _d('noise.drive_amplitude_per_rthz', 0.0,
       'white relative drive-amplitude noise (AGC residual), held per drive cycle (0: off)', 0.0,
       1.0, '1/sqrt(Hz)'),
    _i('adc.bits', 0, 'bits of the sense-position ADC (0: no quantisation)', 0, 52),
    _d('adc.full_scale_m', 1e-8, 'ADC input range +/- full_scale_m (clipped beyond)', 1e-18, 1.0,
       'm'),
    _d('actuator.max_force_n', 0.0,
       'saturation of the sense-axis force actuator, |u| <= max_force_n (0: none)', 0.0, 1e6, 'N'),
    # ---- the discrete loop ----------------------------------------------------
    _i('loop.samples_per_cycle', 64, 'loop samples per drive cycle N', 16, 512),
    # ---- force-balance compensator C (Table II) -------------------------------
    _s('controller.compensator', 'velocity_lead',
       'velocity_lead: C(s) = c w_f s/(s+w_f) discretised; coefficients: C(z) from num_z/den_z',
       ('velocity_lead', 'coefficients')),
    _d('controller.velocity_gain_n_s_per_m', 6.7940e-4,
       'c of the band-limited velocity feedback (R1: m w0, i.e. k_d = 1)', 0.0, 1e6, 'N s/m'),
    _d('controller.velocity_corner_hz', 189703.0,
       'corner w_f/2pi of the velocity feedback (R1: 10 w0)', 1e-3, 1e12, 'Hz'),
    _s('controller.discretization', 'bilinear', 'how C(s) becomes C(z)',
       ('bilinear', 'zoh', 'foh', 'backward_diff')),
    ParamSpec('controller.num_z', 'double_array', [0.0],
              'C(z) numerator in powers of z^-1, position [m] to force [N]; u_C = -C y',
              unit='N/m'),
    ParamSpec('controller.den_z', 'double_array', [1.0], 'C(z) denominator, den_z[0] = 1'),
    _d('controller.nominal_mode_mismatch', 0.0,
       'mode mismatch of the design model used for the loop phase at w_x', -0.2, 0.2),
    # ---- adaptive add-on (Table II) -------------------------------------------
    _b('addon.enabled', True,
       'run the adaptive add-on; off gives the conventional force balance alone'),
    _d('addon.bpf_center_ratio', 1.0, 'band-pass centre / drive frequency', 0.5, 2.0),
    _d('addon.bpf_bandwidth_hz', 500.0, 'band-pass -3 dB width', 1e-3, 1e9, 'Hz'),
    _i('addon.bpf_order', 2, 'band-pass order: 2 (one resonator) or 4 (two cascaded)', 2, 4),
    _d('addon.rate_bandwidth_hz', 50.0,
       'rate-estimate bandwidth a/2pi (eq. 16); sets gamma_Omega', 1e-6, 1e9, 'Hz'),
    _d('addon.quadrature_bandwidth_hz', 50.0,
       'quadrature-estimate bandwidth; sets gamma_q', 1e-6, 1e9, 'Hz'),
    _b('addon.hold_compensated_regressor', True,
       'build f_hat with the hold-equivalent regressor (half-sample advance) so a ZOH force '
       'cancels the continuous one'),
    _b('addon.compensate_psi', True,
       'rotate the regressor of the adaptation law by psi (decouples rate/quadrature)'),
    _i('addon.block_samples', 64, 'samples per compensation update (u_C block)', 1, 1 << 20),
    _i('addon.staleness_blocks', 1,
       'blocks between the end of a u_C block and the use of its compensation', 0, 64),
    _d('addon.initial_rate_rad_s', 0.0, 'initial rate estimate', -1e4, 1e4, 'rad/s'),
    _d('addon.initial_quadrature_rad_s', 0.0,
       'initial quadrature estimate, as an equivalent rate', -1e7, 1e7, 'rad/s'),
    # ---- conventional demodulator ---------------------------------------------
    _d('demodulator.lpf_cutoff_hz', 50.0,
       'Butterworth low-pass cut-off of the cos/sin demodulator', 1e-6, 1e9, 'Hz'),
    _i('demodulator.lpf_order', 2, 'Butterworth order', 1, 8),
    _b('demodulator.compensate_loop_phase', True,
       'demodulate with references rotated by the nominal arg T(w_x) and scaled by 1/|T|'),
    # ---- drive loop (beyond the paper: issue 11) ------------------------------
    _b('drive.enabled', False,
       'simulate the drive axis (mass-spring-damper coupled to the sense axis) held by an AGC '
       'and a PLL, instead of the ideal drive X sin(w_x t)'),
    _d('drive.position_noise_m_per_rthz', 1.1118e-12,
       'one-sided drive pick-off noise density', 0.0, 1e-3, 'm/sqrt(Hz)'),
    _d('drive.force_noise_n_per_rthz', 0.0,
       'one-sided drive actuator force noise density, on top of the Brownian 4 k_B T d_xx',
       0.0, 1.0, 'N/sqrt(Hz)'),
    _d('drive.nco_center_ratio', 1.0,
       'PLL centre (and start) frequency / drive resonance w_x', 0.9, 1.1),
    _d('drive.pll_bandwidth_hz', 100.0, 'natural frequency of the type-2 PLL', 1e-3, 1e7, 'Hz'),
    _d('drive.pll_damping', 0.707, 'damping ratio of the PLL', 0.05, 10.0),
    _d('drive.agc_bandwidth_hz', 100.0, 'natural frequency of the amplitude loop (AGC)', 1e-3,
       1e7, 'Hz'),
    _d('drive.agc_damping', 0.707, 'damping ratio of the AGC', 0.05, 10.0),
    _d('drive.demod_lpf_hz', 1000.0, 'Butterworth low-pass of the drive I/Q demodulator', 1e-3,
       1e9, 'Hz'),
    _i('drive.demod_lpf_order', 4, 'order of the drive I/Q low-pass', 1, 8),
    _d('drive.max_force_ratio', 4.0,
       'drive actuator saturation, as a multiple of the force that holds X at resonance',
       1.0, 1e6),
    # ---- on-line mode tuning (eq. 25; issue 11) ------------------------------------
    _b('tuner.enabled', False,
       'tune the sense stiffness on line: minimise the power of the band-passed control output '
       '(eq. 25) through the sense/tuning voltage'),
    _d('tuner.bias_voltage_v', 10.0,
       'tuning voltage at which the modes match when gyro.mode_mismatch = 0 (the design point)',
       0.0, 1e4, 'V'),
    _d('tuner.softening_n_per_m_per_v2', 0.032392,
       'electrostatic spring softening k_e: k_yy(V) = k_yy(bias) - k_e (V^2 - V_bias^2)',
       1e-12, 1e6, 'N/(m V^2)'),
    _d('tuner.voltage_min_v', 0.0, 'lowest tuning voltage the plant applies', 0.0, 1e4, 'V'),
    _d('tuner.voltage_max_v', 14.0, 'highest tuning voltage the plant applies', 0.0, 1e4, 'V'),
    _d('tuner.initial_voltage_v', 10.0, 'tuning voltage before the first command', 0.0, 1e4, 'V'),
    _d('tuner.bpf_bandwidth_hz', 100.0, "the tuner's own band-pass -3 dB width", 1e-3, 1e9, 'Hz'),
    _i('tuner.bpf_order', 4, "the tuner's band-pass order: 2 or 4 (sharp: an unbiased minimum)",
       2, 4),
    _i('tuner.window_blocks', 2000,
       'blocks (addon.block_samples) per dither half-period: one power measurement', 2, 1 << 20),
    _i('tuner.settle_blocks', 100,
       'blocks at the start of each half-period left out of the measurement (loop transients)',
       0, 1 << 20),
    _d('tuner.dither_ratio', 0.0025, 'dither of the sense frequency, +/- (w_y change / w_x)',
       1e-7, 0.05),
    _d('tuner.gain', 0.05,
       'fraction of the estimated offset from the minimum the center moves per dither period',
       1e-6, 1.0),
    _i('tuner.max_boost', 16,
       'far-field step growth: after 3 steps of one sign the step doubles at each further one, '
       'up to this factor', 1, 4096),
    _d('tuner.max_step_ratio', 0.003, 'largest step of the sense frequency per dither period',
       1e-9, 0.1),
    # ---- outputs and run --------------------------------------------------------
    _d('output_rate_hz', 10000.0,
       'rate of the estimate topics (boxcar mean over each interval)', 1e-3, 1e9, 'Hz'),
    _d('duration_s', 0.03, 'simulated time of a run; every node exits at its end', 0.0, 1e6, 's'),
    _i('clock_period_samples', 64, 'loop samples between /clock messages', 1, 1 << 30),
    _b('publish_clock', True,
       'the plant publishes /clock (with several gyros in one graph, let one plant do it)'),
    _d('loop_timeout_s', 10.0,
       'wall time a node waits for a loop message before stopping the graph', 0.1, 1e6, 's'),
    _d('startup_timeout_s', 120.0,
       'wall time a node waits for its loop peers to be matched and for their first loop message '
       'before it gives up, naming the peers still missing (no loop_timeout_s runs before that)',
       0.1, 1e6, 's'),
    _i('wait_for_observers', 0,
       'before sample 0, wait until this many observers (recorders, probes) subscribe to every '
       'topic the node publishes, besides its loop peer', 0, 1000),
    _s('frame_id', 'gyro',
       'frame_id of every stamped message (the gyro frame; z is the sensed axis)'),
    _b('intra_process', True,
       'gyro_composed only: hand each loop message straight to the node that consumes it in the '
       'process (it is still published for observers); false: every loop message goes through '
       'DDS'),
    _i('cpu', -1,
       "pin the node's process to this CPU core, -1: no pinning (strict lockstep runs fastest "
       'with plant and force_balance on one core, the add-on on another)', -1, 1023),
    # ---- scenario ---------------------------------------------------------------
    ParamSpec('scenario.components', 'string_array', ['step'],
              'sum of rate profiles: any of ' + ', '.join(SCENARIO_COMPONENTS)),
    _d('scenario.sample_rate_hz', 100000.0,
       'rate of rate_input samples (each held until the next)', 1e-3, 1e10, 'Hz'),
    _d('scenario.lead_s', 0.0005, 'how far the scenario may run ahead of the plant (simulated)',
       0.0, 1e3, 's'),
    _d('scenario.constant.rate_rad_s', 0.0, 'constant rate', -1e4, 1e4, 'rad/s'),
    _d('scenario.step.rate_rad_s', 0.08726646259971647,
       'step height (R1: 5 deg/s)', -1e4, 1e4, 'rad/s'),
    _d('scenario.step.time_s', 0.0, 'step time', 0.0, 1e6, 's'),
    _d('scenario.sine.amplitude_rad_s', 0.08726646259971647, 'sine amplitude', -1e4, 1e4, 'rad/s'),
    _d('scenario.sine.frequency_hz', 50.0, 'sine frequency', 0.0, 1e9, 'Hz'),
    _d('scenario.sine.phase_rad', 0.0, 'sine phase at t = 0', -1e3, 1e3, 'rad'),
    _d('scenario.chirp.amplitude_rad_s', 0.08726646259971647, 'chirp amplitude', -1e4, 1e4,
       'rad/s'),
    _d('scenario.chirp.start_hz', 1.0, 'chirp start frequency', 0.0, 1e9, 'Hz'),
    _d('scenario.chirp.end_hz', 200.0, 'chirp end frequency', 0.0, 1e9, 'Hz'),
    _d('scenario.chirp.duration_s', 0.1, 'linear sweep time (then it holds end_hz)', 1e-9, 1e6,
       's'),
    _d('scenario.ramp.slope_rad_s2', 1.0, 'ramp slope', -1e9, 1e9, 'rad/s^2'),
    _d('scenario.ramp.start_s', 0.0, 'ramp start', 0.0, 1e6, 's'),
    _d('scenario.ramp.end_s', 1e6, 'ramp end (then it holds)', 0.0, 1e9, 's'),
    _s('scenario.csv.path', '',
       'CSV of time_s,rate_rad_s rows (header optional); relative to the params file'),
    _s('scenario.csv.interpolation', 'linear', 'between CSV rows', ('linear', 'hold')),
    _d('scenario.quadrature_drift_per_s', 0.0,
       'relative linear drift of k_xy: k_xy(t) = k_xy (1 + r t)', -1e6, 1e6, '1/s'),
) + SENSOR_SCHEMA

SCHEMA_BY_NAME: Dict[str, ParamSpec] = {p.name: p for p in SCHEMA}


def schema_markdown() -> str:
    """Return the parameter table of the README (kept equal to the schema by a test)."""
    rows = ['| parameter | type | default | range | meaning |', '|---|---|---|---|---|']
    for p in SCHEMA:
        default = p.default
        if isinstance(default, (list, tuple)):
            default = '[' + ', '.join(str(x) for x in default) + ']'
        rng = p.range_text() if (p.choices or p.low is not None or p.high is not None) else ''
        unit = f' [{p.unit}]' if p.unit else ''
        rows.append(f'| `{p.name}` | {p.kind} | `{default}` | {rng} | {p.description}{unit} |')
    return '\n'.join(rows)
