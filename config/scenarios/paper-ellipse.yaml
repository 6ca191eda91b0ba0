# The paper's ellipse (Section 4.1), literally: no actuator limits, unbounded kinematic law,
# the printed robust term with k_d = 0.5, learning law (38), Gamma = I.
# r_d comes out as -0.15 / (x_d'^2 + y_d'^2) (the paper prints +0.15: NED sign).
name: paper-ellipse
description: >
  x_d = 15 sin(0.1 t), y_d = 10 cos(0.1 t); start (-5, -7, pi/4) at rest; 300 s;
  disturbance 0.3 + 0.2 sgn(nu_i) on every axis.
duration: 300.0
control_rate_hz: 5000.0
physics_rate_hz: 5000.0
plant:
  parameters: skjetne2004
disturbance:
  - type: paper_ellipse
actuator_limits: null
initial:
  eta: [-5.0, -7.0, 0.7853981633974483]
  nu: [0.0, 0.0, 0.0]
trajectory:
  type: ellipse
  a_n: 15.0
  a_e: 10.0
  omega: 0.1
# The literal law spins the model up to ~63 rad/s and ~30 m/s in the first second. As a
# sampled-data loop it diverges at 1 kHz (t = 0.37 s) but stays bounded at 5 kHz, the
# default here (~3 min per controller; docs/results.md); nn_normalised is the same law with the normalised gradient
# Gamma / (1 + ||Y||^2), bounded at 100 Hz too. The sanity bounds are raised for the
# literal law's transient.
sanity:
  max_speed: 200.0
  max_yaw_rate: 200.0
controllers:
  - type: nn_as_specified
    name: nn
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    learning_law: paper38
    robust: paper
    K_d: 0.5
    anti_windup: "off"
    regressor_damping: linear
    regressor_bias: none
    box: none
  - type: nn_as_specified
    name: nn_normalised
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    learning_law: paper38
    robust: paper
    K_d: 0.5
    anti_windup: "off"
    regressor_damping: linear
    regressor_bias: none
    box: none
    normalised: true
