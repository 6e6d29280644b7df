# Microgravity (issue 14): the free object alone (no raft, no tank, no gravity, no drag), six degrees of
# freedom, under four Omnimagnets around the workspace. Every named entry is a runnable scenario:
#   drake-eddy run --scenario_file diagrams/microgravity.yaml --scenario_name NAME
#
# The coil layout: a regular tetrahedron of four Omnimagnets 0.15 m from the workspace centre (the
# origin), at (+-1, +-1, +-1) x 0.15 / sqrt(3) m with an even number of minus signs. Chosen by the
# wrench it can reach in every direction at the centre (drake_eddy.control.workspace, README
# "Microgravity"): for each of 212 directions of the 6-D wrench [tau; f], with torques scaled by the
# ratio of one coil's best torque to its best force at that distance (tau_theta(90) / f_phi(90) =
# 4 rho / 9), the largest wrench along it that the multi-coil allocator meets within 1% (coils at
# 8.5-11.5 Hz, 1 Hz apart, M <= 40 A m^2, the copper sphere), then a local search from the four
# worst directions. The smallest over the directions, in newtons of force (python -m
# drake_eddy.control.workspace): octahedron (6 coils) 5.4e-4 N, tetrahedron (4) 5.1e-4 N, cube corners
# (8) 4.0e-4 N, a ring in one plane (4) 3.1e-4 N, the water rig's four coils below the object (at the
# same distance) 1.4e-4 N. The tetrahedron reaches within 6% of the octahedron in its worst direction
# with two coils fewer: the most per coil (with more coils the allocator, which drives at most four at
# once in this band, gains little). 0.15 m keeps a 20 mm sphere 70 mm clear of the
# 70 mm Omnimagnet cubes, 7.5 radii from the dipoles (the far-field model's error ~ (r/rho)^2 = 2%).
# torque_weight 225 m^-2 = (9 / (4 x 0.15 m))^2 weighs torque and force in the same units in the
# allocation.

Microgravity: &microgravity
  rig:
    coils:
      - {position: [0.0866025, 0.0866025, 0.0866025], rpy_deg: [0, 0, 0], gain: 4.94, current_limit: 15.0}
      - {position: [0.0866025, -0.0866025, -0.0866025], rpy_deg: [0, 0, 0], gain: 4.94, current_limit: 15.0}
      - {position: [-0.0866025, 0.0866025, -0.0866025], rpy_deg: [0, 0, 0], gain: 4.94, current_limit: 15.0}
      - {position: [-0.0866025, -0.0866025, 0.0866025], rpy_deg: [0, 0, 0], gain: 4.94, current_limit: 15.0}
    m_max: 40.0
    freq_hz: 10.0
    max_freq_hz: 30.0
    coil_period: 0.05
  object: {shape: copper_sphere, model: truth}
  raft: {variant: free, initial_position: [0.0, 0.0, 0.0], initial_rpy_deg: [0.0, 0.0, 0.0]}
  sensor: {kind: ideal, rate_hz: 30.0, position_noise_m: 2.0e-4, rotation_noise_rad: 2.0e-3}
  controller: &microgravity_controller
    period: 0.2
    position_bandwidth: 0.3
    damping_ratio: 1.0
    torque_weight: 225.0
    spatial: {allocator: multi_coil, freq_bounds_hz: [8.5, 11.5], min_separation_hz: 1.0, attitude_bandwidth: 0.5,
              detumble_rate_deg_s: 0.2, detumble_dwell_s: 2.0}
  trajectory: {kind: pose_hold, position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], duration: 60.0}
  time_step: 0.05
  duration: 60.0
  seed: 0

# From about 1 cm and 20 deg off (10.2 mm, 20.3 deg) to the held pose at the centre.
MicrogravityHold:
  <<: *microgravity
  raft: {variant: free, initial_position: [0.008, -0.005, 0.004], initial_rpy_deg: [12.0, -10.0, 12.0]}

# A 3-D path with reorientations: out and back through four poses within 25 mm of the centre, turning
# by up to 90 deg about tilted axes on the way, at up to 1 mm/s and 0.05 rad/s, then holding the last.
MicrogravityPath:
  <<: *microgravity
  trajectory:
    kind: pose_path
    waypoints:
      - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      - [0.02, 0.0, 0.01, 0.0, 0.0, 90.0]
      - [0.02, 0.015, -0.01, 30.0, -20.0, 90.0]
      - [-0.01, 0.01, 0.0, -30.0, 45.0, 0.0]
      - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    speed: 1.0e-3
    angular_speed: 0.05
    max_acceleration: 2.0e-4
  duration: 200.0

# A copper sphere tumbling at 20 deg/s about a tilted axis, (1, -2, 3) / sqrt(14): despun below
# 0.5 deg/s, then its attitude held where the despin left it, all at its starting position.
MicrogravityDetumble:
  <<: *microgravity
  raft: {variant: free, initial_position: [0.0, 0.0, 0.0], initial_rpy_deg: [0.0, 0.0, 0.0],
         initial_spatial_velocity: [0.0932857, -0.1865714, 0.2798571, 0.0, 0.0, 0.0]}
  trajectory: {kind: detumble}
  duration: 60.0

# Radius and conductivity unknown: an aluminium sphere (20 mm, 3.5e7 S/m), the controller starting from
# the belief 30 mm and copper's 5.8e7 S/m, learning both online (SpatialAdaptiveEstimator: Gauss-Newton
# on the acceleration loss over 100 windows of 2 x 2 s, 1 s apart, from the pose sensor's frames) while it
# follows a path that keeps turning (eight legs, each turning by 40-57 deg about a different axis while
# moving 15-18 mm; the rotation is what separates r from sigma). The density is known (the material's).
# 100 windows, not 50: with 50 the pose noise of seed 0 left the radius 4.2% off at the end (seeds 1-3:
# within 1.5%); with 100, seeds 0-3 end within 2.3% (radius) and 1.2% (conductivity) here and on the
# radius step, as the design study's Gauss-Newton x 100 cell did (README "Microgravity").
MicrogravityAdaptive: &microgravity_adaptive
  <<: *microgravity
  object: {shape: aluminium_sphere, model: truth}
  controller: &adaptive_controller
    <<: *microgravity_controller
    radius: 0.03
    conductivity: 5.8e7
    adaptive: {method: gauss_newton, loss: acceleration, window: 100, baseline: 2.0, stride: 1.0,
               max_radius_std: 1.0e-3, radius_bounds: [0.005, 0.06], conductivity_bounds: [1.0e7, 7.0e7],
               estimate_conductivity: true}
  trajectory: &turning_path
    kind: pose_path
    waypoints:
      - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      - [0.015, 0.0, 0.0, 0.0, 0.0, 40.0]
      - [0.015, 0.015, 0.0, 40.0, 0.0, 40.0]
      - [0.0, 0.015, 0.01, 40.0, 40.0, 0.0]
      - [0.0, 0.0, 0.01, 0.0, 40.0, -40.0]
      - [-0.015, 0.0, 0.0, -40.0, 0.0, -40.0]
      - [-0.015, -0.015, -0.01, -40.0, -40.0, 0.0]
      - [0.0, -0.015, 0.0, 0.0, -40.0, 40.0]
      - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    speed: 2.0e-3
    angular_speed: 0.2
    max_acceleration: 5.0e-4
    max_angular_acceleration: 0.05
  duration: 200.0

# The paper's abrupt radius change in six degrees of freedom: a copper sphere, known at first (20 mm,
# both parameters still estimated), becomes a 15 mm one at 70 s, on the turning path.
MicrogravityRadiusStep:
  <<: *microgravity_adaptive
  object: {shape: copper_sphere, model: truth, radius_step_time: 70.0, radius_step_to: 0.015}
  controller:
    <<: *adaptive_controller
    radius: 0.02
    conductivity: 5.8e7

# On the water: the planar raft (the default rig, diagrams/rig.yaml) starts on the square's first corner
# spinning at 0.3 rad/s (17 deg/s); the planar stack despins it and brings it back onto the square.
RaftDetumble:
  object: {shape: copper_sphere}
  raft: {variant: planar, initial_xy: [-0.05, -0.05], initial_yaw_deg: 0.0,
         initial_spatial_velocity: [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]}
  sensor: {kind: ideal, rate_hz: 30.0, position_noise_m: 2.0e-4, rotation_noise_rad: 2.0e-3}
  controller: {period: 0.2, allocator: continuous}
  trajectory: {kind: square, center: [0.0, 0.0], size: 0.1, speed: 5.0e-4, yaw_rate: 0.02,
               max_acceleration: 1.0e-4, heading_deg: 0.0}
  duration: 120.0
  seed: 0
