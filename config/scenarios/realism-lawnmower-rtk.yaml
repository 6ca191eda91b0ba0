# realistic-lawnmower as a boat sees it: realism-circle-rtk's RTK-GNSS + compass noise
# (issue 18: pose 2 cm, heading 0.5 deg, velocities 2 cm/s, yaw rate 0.2 deg/s) on every
# stream the controllers take; they run behind the Kalman filter (estimator: auto). A
# held-out set of config/tune/realistic-noisy.yaml (a reference no study trains on).
# Where these values come from: docs/sensors.md.
name: realism-lawnmower-rtk
description: >
  4 x 30 m legs, 8 m spacing, 0.4 m/s, 10 s corner blends; current 0.08 m/s east;
  start (-3, -2, 0.3) at rest; |tau| <= [8, 4, 2.5] (reverse surge 4 N).
  White noise 0.02 m, 0.5 deg, 0.02 m/s, 0.2 deg/s (seeded).
duration: 400.0
control_rate_hz: 50.0
physics_rate_hz: 1000.0
current:
  velocity_ned: [0.0, 0.08]
actuator_limits:
  tau_max: [8.0, 4.0, 2.5]
  tau_min: [-4.0, -4.0, -2.5]
initial:
  eta: [-3.0, -2.0, 0.3]
trajectory:
  type: lawnmower
  start: [0.0, 0.0]
  leg_length: 30.0
  spacing: 8.0
  legs: 4
  heading: 0.0
  speed: 0.4
  blend_time: 10.0
sensors:
  seed: 18
  position: {sigma: 0.02}
  heading: {sigma: 0.008726646259971648}    # 0.5 deg
  velocity: {sigma: 0.02}
  yaw_rate: {sigma: 0.003490658503988659}   # 0.2 deg/s
controllers:
  - type: nn
    name: nn
    # the bound of the kinematic law as these figures were measured (docs/results.md); the
    # default since is [1.0, 0.5, 0.4], as in the service (realism-circle-rtk: 0.00720 m)
    nu_max: null
  - type: smc
    name: smc
    boundary_layer: 0.05
    nominal:
      parameters: skjetne2004
  - type: pid
    name: pid_tuned
    tuning: pole_placement
    bandwidth: [0.5, 0.5, 0.5]
    nominal:
      parameters: skjetne2004
