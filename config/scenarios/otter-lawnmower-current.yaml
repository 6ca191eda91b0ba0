# Otter USV (twin thrusters) on a lawnmower survey: 4 legs of 40 m, 10 m apart, 0.5 m/s, in a 0.1 m/s current across the legs.
name: otter-lawnmower-current
description: Otter USV, lawnmower 4 x 40 m legs, 10 m spacing, 0.5 m/s, 16 s turns; current 0.1 m/s east.
duration: 480.0
control_rate_hz: 50.0
physics_rate_hz: 200.0
plant:
  parameters: otter
actuators:
  type: twin
current:
  velocity_ned: [0.0, 0.1]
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
controllers:
  - type: una_nn
    name: una_nn
  - type: una_nn
    name: una_nn_no_learning
    learning: false
  - type: los_pid
    name: los_pid
    k_i: 0.5
