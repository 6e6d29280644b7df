# The robustness sweep (issue 13; notebooks/robustness_study.ipynb, README "Robustness"): the copper
# sphere's square of square.yaml (1200 s, ideal marker sensor) with each non-ideality of the Realistic
# scenarios alone, then all together (the lens distortion needs the rendered camera: the notebook's
# camera study). The three-mode baseline is the same trials with --scenario_text
# "controller: {allocator: canonical}".
#   drake-eddy sweep --scenario_file diagrams/robustness.yaml --scenario_names RobustIdeal,RobustAll --seeds 0-2

RobustIdeal: &ideal
  object: {shape: copper_sphere}
  raft: {variant: planar, initial_xy: [-0.05, -0.05], initial_yaw_deg: 0.0}
  sensor: {kind: ideal, rate_hz: 30.0, position_noise_m: 2.0e-4, rotation_noise_rad: 2.0e-3}
  controller: {period: 0.2, allocator: continuous}
  trajectory: {kind: square, center: [0.0, 0.0], size: 0.1, speed: 5.0e-4, yaw_rate: 0.02,
               max_acceleration: 1.0e-4, heading_deg: 0.0}
  duration: 1200.0
  seed: 0

# The rig's true coils, drag and object placement off the calibrated values.
RobustCalibration:
  <<: *ideal
  realism:
    calibration_errors: &calibration {coil_gain_std: 0.01, coil_axis_std_deg: 1.0, coil_position_std_m: 0.001,
                                      drag_std: 0.1, object_offset_std_m: 0.001}

# The same errors one kind at a time: the coils' gains, axes and positions; the drag; the object's offset.
RobustCoilErrors:
  <<: *ideal
  realism:
    calibration_errors: {coil_gain_std: 0.01, coil_axis_std_deg: 1.0, coil_position_std_m: 0.001}

RobustDragError:
  <<: *ideal
  realism:
    calibration_errors: {drag_std: 0.1}

RobustObjectOffset:
  <<: *ideal
  realism:
    calibration_errors: {object_offset_std_m: 0.001}

# The windings against 24 V (the allocator knows the limit), the current loop's lag and its noise.
RobustElectrical:
  <<: *ideal
  rig: &electrical_rig
    current_lag_time_constant: 0.001
    electrical: {voltage_limit_v: 24.0, inductance_h: 0.05, allocator_uses_limit: true}
  realism:
    coils: &coil_noise {current_noise_a: 0.05}

# The same windings, the allocator planning with m_max (40 A m^2) and the coils saturating at 34.
RobustElectricalUnaware:
  <<: *ideal
  rig:
    current_lag_time_constant: 0.001
    electrical: {voltage_limit_v: 24.0, inductance_h: 0.05, allocator_uses_limit: false}
  realism:
    coils: *coil_noise

# The camera's timing: 0.1 s latency, 3 ms exposure jitter, 2% dropped frames.
RobustCamera:
  <<: *ideal
  sensor: &camera_sensor {kind: ideal, rate_hz: 30.0, position_noise_m: 2.0e-4, rotation_noise_rad: 2.0e-3,
                          dropout_probability: 0.02}
  realism:
    camera: &camera_timing {latency_s: 0.1, exposure_jitter_s: 0.003}

# The water's slow currents and the raft's tilt.
RobustWater:
  <<: *ideal
  realism:
    water: &water {force_std_n: 2.0e-6, torque_std_nm: 2.0e-8, time_constant_s: 30.0, tilt_std_rad: 0.002,
                   tilt_time_constant_s: 5.0}

# Everything above at once (on the ideal sensor).
RobustAll:
  <<: *ideal
  rig: *electrical_rig
  sensor: *camera_sensor
  realism:
    calibration_errors: *calibration
    coils: *coil_noise
    camera: *camera_timing
    water: *water
