# realistic-circle cut to 1 s at 50 Hz (physics 500 Hz): cheap runs for the sweep tests.
name: tiny-circle
duration: 1.0
control_rate_hz: 50.0
physics_rate_hz: 500.0
disturbance:
  - type: paper_circle
    scale: [0.3, 0.3, 0.09]
actuator_limits:
  tau_max: [8.0, 4.0, 2.5]
initial:
  eta: [-5.0, -7.0, 0.7853981633974483]
trajectory:
  type: circle
  radius: 10.0
  omega: 0.05
controllers:
  - type: nn_as_specified
    name: nn
    k: [3.0, 3.0, 0.3]
    nu_max: [1.0, 0.5, 0.4]
  - type: smc
    name: smc
    boundary_layer: 0.05
  - type: pid
    name: pid
    K_P: [20.0, 20.0, 5.0]
    K_D: [30.0, 30.0, 3.75]
    K_I: [3.0, 3.0, 0.75]
