# Realistic variant of the paper's circle (Section 4.2), defined exactly so that its figures
# can be compared with an independent reference: radius 10 m at 0.5 m/s, real Cybership II
# actuator limits, the paper's disturbance scaled down, bounded kinematic commands.
name: realistic-circle
description: >
  x_d = 10 sin(0.05 t), y_d = 10 cos(0.05 t); start (-5, -7, pi/4) at rest; 400 s;
  |tau| <= [8 N, 4 N, 2.5 N m]; paper circle disturbance x (0.3, 0.3, 0.09).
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
# nn is the issue's exact definition (no anti-windup term); it gets the controller's defaults
# for everything it does not set (command shaping, regressor columns, parameter box), see
# docs/results.md. nn_as_specified spells out the original definition (whole-command tanh
# bound, paper regressor, no box): it reproduces the independent reference (~0.019 m).
# nn_antiwindup freezes learning on saturated axes; nn_no_learning is the Gamma = 0
# comparison; nn_default is `type: nn` with only the gains given (the best configuration),
# nn_default_no_learning the same with learning off;
# smc is given the plant's model as its nominal model (stated below), pid_tuned is placed
# on the same nominal model, pid has the paper's gains.
controllers:
  - type: nn_as_specified
    name: nn
    anti_windup: "off"
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    learning_law: paper38
    robust: tanh
    K_d: 0.5
    eps: 0.05
    nu_max: [1.0, 0.5, 0.4]
  - type: nn_as_specified
    name: nn_antiwindup
    anti_windup: freeze
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    robust: tanh
    K_d: 0.5
    eps: 0.05
    nu_max: [1.0, 0.5, 0.4]
  - type: nn_as_specified
    name: nn_no_learning
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    learning: false
    robust: tanh
    K_d: 0.5
    eps: 0.05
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
  - type: nn
    name: nn_default
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    nu_max: [1.0, 0.5, 0.4]
  - type: nn
    name: nn_default_no_learning
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    nu_max: [1.0, 0.5, 0.4]
    learning: false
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
  - type: pid
    name: pid
