# Otter USV (twin thrusters) on a figure-eight (20 m x 2 x 10 m lobes, ~0.5 m/s) in a 0.1 m/s current.
name: otter-figure-eight-current
description: Otter USV, figure-eight a_n = 20 m, a_e = 10 m, omega = 0.02 rad/s, current 0.1 m/s east.
duration: 630.0
control_rate_hz: 50.0
physics_rate_hz: 200.0
plant:
  parameters: otter
actuators:
  type: twin
current:
  velocity_ned: [0.0, 0.1]
initial:
  eta: [-2.0, 2.0, 0.5]
trajectory:
  type: figure_eight
  a_n: 20.0
  a_e: 10.0
  omega: 0.02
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
