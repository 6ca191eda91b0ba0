# Otter USV (twin thrusters) on a lawnmower survey: 4 legs of 40 m, 10 m apart, 0.5 m/s.
name: otter-lawnmower
description: Otter USV, lawnmower 4 x 40 m legs, 10 m spacing, 0.5 m/s, 16 s turns.
duration: 480.0
control_rate_hz: 50.0
physics_rate_hz: 200.0
plant:
  parameters: otter
actuators:
  type: twin

initial:
  eta: [-2.0, -2.0, 0.0]
trajectory:
  type: lawnmower
  start: [0.0, 0.0]
  leg_length: 40.0
  spacing: 10.0
  legs: 4
  heading: 0.0
  speed: 0.5
  blend_time: 16.0
metrics:
  ss_window: [60.0, 420.0]
# gains: tools/underactuated_grid.py on otter-circle-current (150 s), 12 candidates each
controllers:
  - type: una_nn
    name: una_nn
    k: 1.59
    K_c: [27.9, 13.95]
    K_e: 10.8
    Gamma: 44.7
    Gamma_bias: 59.5
  - type: una_nn
    name: una_nn_no_learning
    k: 1.59
    K_c: [27.9, 13.95]
    K_e: 10.8
    learning: false
  - type: los_pid
    name: los_pid
    delta: 4.49
    k_i: 1.16
    k_psi: 1.84
    kp_u: 254.0
    ki_u: 10.9
    kp_r: 22.7
    ki_r: 14.7
