# Otter USV (twin thrusters) on a figure-eight (20 m x 2 x 10 m lobes, ~0.5 m/s).
name: otter-figure-eight
description: Otter USV, figure-eight a_n = 20 m, a_e = 10 m, omega = 0.02 rad/s.
duration: 630.0
control_rate_hz: 50.0
physics_rate_hz: 200.0
plant:
  parameters: otter
actuators:
  type: twin

initial:
  eta: [-2.0, 2.0, 0.5]
trajectory:
  type: figure_eight
  a_n: 20.0
  a_e: 10.0
  omega: 0.02
controllers:
  - type: una_nn
    name: una_nn
  - type: una_nn
    name: una_nn_no_learning
    learning: false
  - type: los_pid
    name: los_pid
    k_i: 0.5
