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
controllers:
  - type: una_nn
    name: una_nn
  - type: una_nn
    name: una_nn_no_learning
    learning: false
  - type: los_pid
    name: los_pid
    k_i: 0.5
