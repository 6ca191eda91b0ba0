# realistic-circle for 2000 s: does ||W|| keep growing? (issue 13: < 5 % between 1000 s and 2000 s)
name: realistic-circle-long
description: >
  realistic-circle, 2000 s.
duration: 2000.0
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
metrics:
  ss_window: [1000.0, 2000.0]
controllers:
  - type: nn
    name: nn_default
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    nu_max: [1.0, 0.5, 0.4]
  - type: nn_as_specified
    name: nn_as_specified
    anti_windup: "off"
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    learning_law: paper38
    robust: tanh
    K_d: 0.5
    eps: 0.05
    nu_max: [1.0, 0.5, 0.4]
    command_shaping: saturate
    regressor_damping: linear
    regressor_bias: none
    box: none
  - type: smc
    name: smc
    boundary_layer: 0.05
    nominal:
      parameters: skjetne2004
