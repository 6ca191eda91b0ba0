# Otter USV (twin fixed thrusters: surge force and yaw moment only) on a circle of radius 10 m
# at 0.5 m/s in a steady 0.1 m/s current from the west. docs/underactuated.md.
name: otter-circle-current
description: >
  Otter USV (MSS otter, 3-DOF), circle r = 10 m at 0.5 m/s, current 0.1 m/s east;
  twin thrusters with shaft lag (119.7 N ahead, 66.7 N astern each); start 2 m off, at rest.
duration: 300.0
control_rate_hz: 50.0
physics_rate_hz: 200.0
plant:
  parameters: otter
current:
  velocity_ned: [0.0, 0.1]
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
