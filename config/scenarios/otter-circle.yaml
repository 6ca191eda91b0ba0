# Otter USV (twin thrusters) on a circle of radius 10 m at 0.5 m/s, calm water.
name: otter-circle
description: Otter USV, circle r = 10 m at 0.5 m/s, no current; start 2 m off, at rest.
duration: 300.0
control_rate_hz: 50.0
physics_rate_hz: 200.0
plant:
  parameters: otter
actuators:
  type: twin
initial:
  eta: [-2.0, 12.0, 0.0]
trajectory:
  type: circle
  radius: 10.0
  omega: 0.05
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
