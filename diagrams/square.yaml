# Closed-loop trajectory tracking on the default rig (see rig.yaml): the paper's square and Block U.
#   drake-eddy run --scenario_file diagrams/square.yaml --scenario_name SquareCopper
# The square: side 0.1 m centred on the tank, first edge along +x from the corner (-0.05, -0.05),
# 0.5 mm/s on the edges, turning in place at 0.02 rad/s at each corner (about 20 min in all).

SquareCopper: &square_copper
  object: {shape: copper_sphere}
  raft: {variant: planar, initial_xy: [-0.05, -0.05], initial_yaw_deg: 0.0}
  sensor: {kind: ideal, rate_hz: 30.0, position_noise_m: 2.0e-4, rotation_noise_rad: 2.0e-3}
  controller: {period: 0.2, allocator: continuous}
  trajectory: {kind: square, center: [0.0, 0.0], size: 0.1, speed: 5.0e-4, yaw_rate: 0.02,
               max_acceleration: 1.0e-4, heading_deg: 0.0}
  duration: 1200.0
  seed: 0

SquareCopperCanonical:
  <<: *square_copper
  controller: {period: 0.2, allocator: canonical}

SquareAluminium: &square_aluminium
  <<: *square_copper
  object: {shape: aluminium_sphere}

SquareAluminiumCanonical:
  <<: *square_aluminium
  controller: {period: 0.2, allocator: canonical}

# The University of Utah "Block U" outline, 0.2 m tall, traced at constant heading at 0.25 mm/s
# (about 72 minutes, as in the paper's Fig. 1). Starts at the outline's first vertex.
BlockUCopper: &block_u_copper
  <<: *square_copper
  raft: {variant: planar, initial_xy: [-0.08, 0.1], initial_yaw_deg: 0.0}
  trajectory: {kind: block_u, center: [0.0, 0.0], size: 0.2, speed: 2.5e-4, yaw_rate: 0.02,
               max_acceleration: 1.0e-3, heading_deg: 0.0}
  duration: 4380.0

BlockUAluminium:
  <<: *block_u_copper
  object: {shape: aluminium_sphere}

# The same square seen through the rendered overhead camera (640x480, 30 fps, RenderEngineVtk) and the
# ArucoEstimator instead of the ideal marker sensor.
SquareCopperCamera:
  <<: *square_copper
  sensor: {kind: rendered, position_noise_m: 5.0e-4, rotation_noise_rad: 5.0e-3}

# Adaptive estimation (the paper's main contribution): the controller starts believing the sphere is
# 30 mm in radius (50% off) and estimates it online (Gauss-Newton on the acceleration loss over 25
# windows of 10 s, one step per control step). The conductivity is held at the material's nominal
# value: with both free, the square's data pin down the radius to a few percent but leave sigma
# wandering between its bounds (README, "Identifiability").
SquareCopperAdaptive: &square_copper_adaptive
  <<: *square_copper
  controller:
    period: 0.2
    allocator: continuous
    radius: 0.03
    conductivity: 5.8e7
    adaptive: {method: gauss_newton, loss: acceleration, window: 25, estimate_conductivity: false}

SquareAluminiumAdaptive:
  <<: *square_copper_adaptive
  object: {shape: aluminium_sphere}
  controller:
    period: 0.2
    allocator: continuous
    radius: 0.03
    conductivity: 3.5e7
    adaptive: {method: gauss_newton, loss: acceleration, window: 25, estimate_conductivity: false}

# The paper's design study: the true radius changes abruptly from 20 mm to 15 mm at 300 s.
RadiusStep:
  <<: *square_copper_adaptive
  object: {shape: copper_sphere, radius_step_time: 300.0, radius_step_to: 0.015}
  controller:
    period: 0.2
    allocator: continuous
    radius: 0.02
    conductivity: 5.8e7
    adaptive: {method: gauss_newton, loss: acceleration, window: 25, estimate_conductivity: false}
  duration: 600.0

# Nonspherical objects with the sphere model as an approximation (the paper's last experiments): the
# simulator uses the anisotropic equivalent-ellipsoid truth model (physics/anisotropic.py); the
# controller believes in a sphere and estimates its radius online from 30 mm.
SquareCuboidAdaptive:
  <<: *square_copper_adaptive
  object: {shape: copper_cuboid}

SquareCylinderAdaptive:
  <<: *square_copper_adaptive
  object: {shape: aluminium_cylinder}
  controller:
    period: 0.2
    allocator: continuous
    radius: 0.03
    conductivity: 3.5e7
    adaptive: {method: gauss_newton, loss: acceleration, window: 25, estimate_conductivity: false}

# The controller of the paper (and of this repository before issue 15), kept for the comparison: PD on
# the pose error with the reference's feed-forward acceleration, no drag feed-forward, no integral
# action, no hysteresis in the coil choice, the least-squares compromise for requests beyond the coils.
# SquareCopper and every scenario above use the controller's defaults (scenario.ControllerConfig).
SquareCopperPaperController: &paper_controller
  <<: *square_copper
  controller: {period: 0.2, allocator: continuous, position_bandwidth: 0.15, yaw_bandwidth: 0.3,
               feed_forward_drag: false, integral_bandwidth: 0.0, switch_margin: null, scale_infeasible: false,
               wrench_gain: null}

SquareCopperCanonicalPaperController:
  <<: *paper_controller
  controller: {period: 0.2, allocator: canonical, position_bandwidth: 0.15, yaw_bandwidth: 0.3,
               feed_forward_drag: false, integral_bandwidth: 0.0, switch_margin: null, scale_infeasible: false,
               wrench_gain: null}

# Several coils at once (issue 15): each active coil at its own frequency within rig.freq_bounds_hz
# (8.5-11.5 Hz by default), at least 1 Hz apart (control.allocation.allocate_multi).
SquareCopperMultiCoil:
  <<: *square_copper
  controller: {period: 0.2, allocator: multi_coil}

# One coil at a time, the frequency chosen within rig.freq_bounds_hz at every step.
SquareCopperBand:
  <<: *square_copper
  controller: {period: 0.2, allocator: continuous, choose_frequency: true}

# A realistic rig (issue 13; drake_eddy/realism.py states each value's source or that it is assumed):
# the rig's true coils, drag and object placement differ from the scenario's calibrated values by seeded
# errors of the size the calibration tools leave; the amplifiers' 24 V against windings of 1.5 Ohm and
# 50 mH (34 A m^2 at 10 Hz, which the allocator plans with), a 1 ms current loop and 0.05 A current
# noise; the rendered camera through a real lens (the estimator undistorts with the calibration that
# `drake-eddy calibrate-camera` made from synthetic chessboards of that lens), 0.1 s latency, 3 ms
# exposure jitter, 2% dropped frames; the water's slow currents and the raft's tilt.
SquareCopperRealistic: &square_copper_realistic
  <<: *square_copper
  rig:
    current_lag_time_constant: 0.001
    electrical: {voltage_limit_v: 24.0, inductance_h: 0.05, allocator_uses_limit: true}
  sensor: {kind: rendered, position_noise_m: 5.0e-4, rotation_noise_rad: 5.0e-3, dropout_probability: 0.02,
           calibration_file: hardware/calibration/sim_realistic_camera.yaml}
  realism: &realistic
    calibration_errors: {coil_gain_std: 0.01, coil_axis_std_deg: 1.0, coil_position_std_m: 0.001, drag_std: 0.1,
                         object_offset_std_m: 0.001}
    coils: {current_noise_a: 0.05}
    camera: {latency_s: 0.1, exposure_jitter_s: 0.003, distortion: [-0.12, 0.05, 0.0005, -0.0003, 0.0]}
    water: {force_std_n: 2.0e-6, torque_std_nm: 2.0e-8, time_constant_s: 30.0, tilt_std_rad: 0.002,
            tilt_time_constant_s: 5.0}

SquareAluminiumRealistic:
  <<: *square_copper_realistic
  object: {shape: aluminium_sphere}
