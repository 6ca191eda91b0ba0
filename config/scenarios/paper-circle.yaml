# The paper's circle comparison (Section 4.2), literally: no actuator limits, unbounded
# kinematic law, the printed robust term (constant k_d), learning law (38), Gamma = I.
# Corrections that are not optional (paper-notes): sign of (13), regressor (18), psi_d / r_d
# derived from the geometry (r_d = -0.1 rad/s in NED, the paper prints +0.1).
name: paper-circle
description: >
  x_d = 10 sin(0.1 t), y_d = 10 cos(0.1 t) (1 m/s); start (-5, -7, pi/4) at rest; 300 s;
  disturbance 1 + 0.1 sin(0.7t) + 0.3 sin(0.5t) + 0.5 cos(0.1t) on every axis; NN vs PID vs SMC.
duration: 300.0
control_rate_hz: 1000.0
physics_rate_hz: 1000.0
plant:
  parameters: skjetne2004
disturbance:
  - type: paper_circle
actuator_limits: null
initial:
  eta: [-5.0, -7.0, 0.7853981633974483]
  nu: [0.0, 0.0, 0.0]
trajectory:
  type: circle
  radius: 10.0
  omega: 0.1
# The literal law spins the model up to ~63 rad/s and ~30 m/s in the first second. As a
# sampled-data loop it diverges at 100 Hz (t = 0.14 s) but stays bounded at 1 kHz, the
# default here (docs/results.md); nn_normalised is the same law with the normalised gradient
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
    K_d: 1.95
    anti_windup: "off"
    regressor_damping: linear
    regressor_bias: none
    box: none
  - type: pid
    name: pid
    K_P: [1.0, 1.0, 0.5]
    K_D: [6.0, 6.0, 1.0]
    K_I: [0.05, 0.04, 0.05]
  - type: smc
    name: smc
    L: [1.0, 5.0, 5.0]
    K: [0.1, 0.1, 0.1]
    Lambda: [1.0, 1.0, 1.0]
    nominal:
      parameters: skjetne2004
  - type: nn_as_specified
    name: nn_normalised
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    learning_law: paper38
    robust: paper
    K_d: 1.95
    anti_windup: "off"
    regressor_damping: linear
    regressor_bias: none
    box: none
    normalised: true
