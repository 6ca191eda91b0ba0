# realistic-circle on Cybership II's own actuators: two main propellers (T = T_nn|n|n -
# T_nu|n|u, forward / reverse coefficient sets, shaft lag and rate limit) with rudders (lift
# from the slipstream) and the bow tunnel thruster, at their positions (docs/paper-notes.md).
# Offline the controller's tau goes through the service's per-thruster allocation
# (asvpilot.allocation.Cybership2Allocator, bounded least squares); the SITL takes
# SET_ACTUATOR_CONTROL_TARGET controls[0..4] (service: encoder.type actuator_control with
# encoder.thrusters). docs/actuators.md.
name: realistic-circle-cybership2
description: >
  realistic-circle (x_d = 10 sin(0.05 t), y_d = 10 cos(0.05 t), 400 s, paper disturbance
  x (0.3, 0.3, 0.09)) on Cybership II's propellers, rudders and bow thruster.
duration: 400.0
control_rate_hz: 100.0
physics_rate_hz: 1000.0
plant:
  parameters: skjetne2004
disturbance:
  - type: paper_circle
    scale: [0.3, 0.3, 0.09]
actuator_limits:            # the controllers' own saturation box (as in realistic-circle)
  tau_max: [8.0, 4.0, 2.5]
actuators:
  type: cybership2
  tau_n_s: 0.1
  n_dot_max: 200.0
initial:
  eta: [-5.0, -7.0, 0.7853981633974483]
  nu: [0.0, 0.0, 0.0]
trajectory:
  type: circle
  radius: 10.0
  omega: 0.05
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
  - type: nn                        # the default NN (only the gains): clips through the allocation
    name: nn_default
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    nu_max: [1.0, 0.5, 0.4]
