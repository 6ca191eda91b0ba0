# A rudder motorboat (one throttle, one rudder: surge force and a yaw moment that needs thrust)
# on a circle of radius 10 m at 0.5 m/s in a 0.1 m/s current. Hull: Cybership II (Skjetne
# 2004), its two propellers driven together and its two rudders together, no bow thruster.
name: motorboat-circle-current
description: >
  Cybership II hull as a motorboat (throttle + rudder), circle r = 10 m at 0.5 m/s,
  current 0.1 m/s east; start 2 m off, at rest.
duration: 300.0
control_rate_hz: 50.0
physics_rate_hz: 500.0
plant:
  parameters: skjetne2004
current:
  velocity_ned: [0.0, 0.1]
actuators:
  type: rudder
initial:
  eta: [-2.0, 12.0, 0.0]
trajectory:
  type: circle
  radius: 10.0
  omega: 0.05
controllers:
  - type: una_nn
    name: una_nn
    l: 0.5
    K_c: [20.0, 5.0]
    K_d: [0.3, 0.1]
    K_e: 2.0
    Gamma: 5.0
    Gamma_bias: 5.0
  - type: una_nn
    name: una_nn_no_learning
    l: 0.5
    K_c: [20.0, 5.0]
    K_d: [0.3, 0.1]
    K_e: 2.0
    learning: false
  - type: los_pid
    name: los_pid
    kp_u: 20.0
    ki_u: 4.0
    kp_r: 5.0
    ki_r: 1.0
