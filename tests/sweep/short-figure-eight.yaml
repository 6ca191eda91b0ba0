# A figure-eight survey pattern at 0.36-0.51 m/s with a seeded, bounded random disturbance
# and real Cybership II actuator limits. Two laps.
name: short-figure-eight
description: >
  Lemniscate x_d = 12 sin(0.03 t), y_d = 6 sin(0.06 t); start (-2, 3, 0) at rest; 420 s;
  |tau| <= [8, 4, 2.5]; random disturbance bounded by [0.8, 0.6, 0.15].
duration: 3.0
control_rate_hz: 50.0
physics_rate_hz: 1000.0
disturbance:
  - type: random
    bound: [0.8, 0.6, 0.15]
    seed: 7
actuator_limits:
  tau_max: [8.0, 4.0, 2.5]
  tau_min: [-4.0, -4.0, -2.5]
initial:
  eta: [-2.0, 3.0, 0.0]
trajectory:
  type: figure_eight
  a_n: 12.0
  a_e: 6.0
  omega: 0.03
controllers:
  - type: nn_as_specified
    name: nn
    nu_max: [1.0, 0.5, 0.4]
    learning_law: sigma
    sigma: 0.001
  - type: pid
    name: pid
  - type: smc
    name: smc
    boundary_layer: 0.05
