# realistic-circle as a boat sees it: RTK-GNSS + compass-grade noise on every stream the
# controllers take (issue 18: pose 2 cm, heading 0.5 deg, velocities 2 cm/s, yaw rate
# 0.2 deg/s), at 100 Hz; the controllers run behind the Kalman filter (estimator: auto).
# Where these values come from: docs/sensors.md.
name: realism-circle-rtk
description: >
  realistic-circle with white noise 0.02 m, 0.5 deg, 0.02 m/s, 0.2 deg/s (seeded); 400 s.
duration: 400.0
control_rate_hz: 100.0
physics_rate_hz: 1000.0
plant:
  parameters: skjetne2004
disturbance:
  - type: paper_circle
    scale: [0.3, 0.3, 0.09]
actuator_limits:
  tau_max: [8.0, 4.0, 2.5]
initial:
  eta: [-5.0, -7.0, 0.7853981633974483]
  nu: [0.0, 0.0, 0.0]
trajectory:
  type: circle
  radius: 10.0
  omega: 0.05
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
