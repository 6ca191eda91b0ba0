# realistic-circle on real actuators: the Cybership II hull driven by four vectored propellers
# (Cybership II main-propeller coefficients, T = T_nn|n|n - T_nu|n|u, forward / reverse sets,
# shaft lag and rate limit) in ArduPilot's OmniX layout, through ArduPilot Rover's MANUAL-mode
# omni mixer (saturation scaling, MOT_THST_EXPO, MOT_SLEWRATE). Offline the controller's tau
# goes through the service's calibrated allocation (asvpilot/allocation.py); the SITL
# (asvpilot-sim sitl --config this file) takes the service's RC channels. docs/actuators.md.
name: realistic-circle-thrusters
description: >
  realistic-circle (x_d = 10 sin(0.05 t), y_d = 10 cos(0.05 t), 400 s, paper disturbance
  x (0.3, 0.3, 0.09)) on an OmniX propeller set through ArduPilot's omni mixer.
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
  type: omni
  n_max: 28.0               # rps: 2.86 N forward, 4.0 N reverse per propeller at rest
  tau_n_s: 0.1
  n_dot_max: 200.0
  motor_x: 0.4
  motor_y: 0.15
  mixer:
    MOT_THST_EXPO: 0.0      # ArduPilot Rover default
    MOT_SLEWRATE: 100.0     # ArduPilot default, %/s
    PILOT_STEER_TYPE: 3     # not the default 0: that reverses steering with negative throttle
  # The service's allocation, as written by asvpilot-calibrate (SITL excitation run, see
  # docs/actuators.md); remove it to get the plain linear encoder (tau / encoder_force_max).
  allocation:
    frame_type: 2
    thst_expo: 0.0
    force_max: [8.1376, 8.1465, 4.3455]
    curve_quadratic: 0.9980
    reverse_ratio: 1.1440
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
