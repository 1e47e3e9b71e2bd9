# A second gyro for `make reproduce`: R1's device with what R1 does not have:
# a 0.2 % sense/drive mismatch unknown to the controller, three times the
# quadrature, half the adaptation bandwidth, a narrower band-pass and a
# faster loop (128 samples per drive cycle).
# Doubles are written with a decimal point: ROS 2 types a YAML value by how it
# is written, and a double parameter given an integer is refused.
/**:
  ros__parameters:
    gyro:
      mass_kg: 0.57e-8                    # Set B proof mass
      drive_stiffness_n_per_m: 80.98      # k_xx = k_yy: w0 = 1.19193e5 rad/s (18.970 kHz)
      mode_mismatch: 0.002                # w_y = 1.002 w_x, unknown to the controller
      sense_quality_factor: 15837.0       # d_yy = 0.0429e-6 N s/m
      drive_quality_factor: 1584.0        # d_xx = 0.429e-6 N s/m (ideal drive: reported only)
      cross_stiffness_n_per_m: 0.24294    # w_xy = 3.0e-3 (quadrature 0.3 %)
      cross_damping_n_s_per_m: 0.0        # d_xy: zero-rate output, not modelled in R1
      drive_amplitude_m: 1.0e-6           # X = 1 um
      length_scale_m: 1.0e-6              # q0 = 1 um
    noise:
      enabled: true
      temperature_k: 300.0                # Brownian: S1 = 4 kB T d_yy / m^2 = 2.19e-11 (m/s^2)^2/Hz
      position_m_per_rthz: 1.1118e-12     # calibrated: q_n* = 7.367e-8, sigma(eq. 20) = 0.56 deg/s
      seed: 7
    loop:
      samples_per_cycle: 128              # 2.428 MHz loop, 411.8 ns per sample
    controller:                           # C(s) = k_d w_f s/(s + w_f), k_d = 1, w_f = 10 (nondim)
      compensator: velocity_lead
      velocity_gain_n_s_per_m: 6.7940e-4  # k_d m w0
      velocity_corner_hz: 189703.0        # 10 f0
      discretization: bilinear
      nominal_mode_mismatch: 0.0
    addon:
      enabled: true
      bpf_center_ratio: 1.0               # B(s) centred on w_x
      bpf_bandwidth_hz: 300.0
      bpf_order: 2
      rate_bandwidth_hz: 25.0
      quadrature_bandwidth_hz: 25.0
      hold_compensated_regressor: true
      compensate_psi: true                # law regressor rotated by psi (discrete loop: psi = -2.8 deg)
      block_samples: 128                  # one compensation per drive cycle
      staleness_blocks: 1                 # applied one cycle after its block ends
      initial_rate_rad_s: 0.0
      initial_quadrature_rad_s: 0.0
    demodulator:
      lpf_cutoff_hz: 50.0
      lpf_order: 2
      compensate_loop_phase: true
    output_rate_hz: 10000.0
    duration_s: 0.03
    clock_period_samples: 128
    publish_clock: true
    loop_timeout_s: 10.0
    wait_for_observers: 0
    frame_id: gyro
    cpu: -1
    intra_process: true                 # gyro_composed: loop messages handed over in the process (and published)
    scenario:
      components: [step]
      sample_rate_hz: 100000.0
      lead_s: 0.0005
      step:
        rate_rad_s: 0.08726646259971647  # 5 deg/s
        time_s: 0.0
