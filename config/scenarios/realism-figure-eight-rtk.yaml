# realistic-figure-eight as a boat sees it: realism-circle-rtk's RTK-GNSS + compass noise
# (issue 18: pose 2 cm, heading 0.5 deg, velocities 2 cm/s, yaw rate 0.2 deg/s) on every
# stream the controllers take; they run behind the Kalman filter (estimator: auto). A
# held-out set of config/tune/realistic-noisy.yaml (a reference no study trains on).
# Where these values come from: docs/sensors.md.
name: realism-figure-eight-rtk
description: >
  Lemniscate x_d = 12 sin(0.03 t), y_d = 6 sin(0.06 t); start (-2, 3, 0) at rest; 420 s;
  |tau| <= [8, 4, 2.5]; random disturbance bounded by [0.8, 0.6, 0.15].
  White noise 0.02 m, 0.5 deg, 0.02 m/s, 0.2 deg/s (seeded).
duration: 420.0
control_rate_hz: 50.0
physics_rate_hz: 1000.0
disturbance:
  - type: random
    bound: [0.8, 0.6, 0.15]
    seed: 7
actuator_limits:
  tau_max: [8.0, 4.0, 2.5]
  tau_min: [-4.0, -4.0, -2.5]
initial:
  eta: [-2.0, 3.0, 0.0]
trajectory:
  type: figure_eight
  a_n: 12.0
  a_e: 6.0
  omega: 0.03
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
