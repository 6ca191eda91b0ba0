# realistic-station-keeping for 2000 s (issue 13: ||W|| growth < 5 % between 1000 s and
# 2000 s). Station keeping in a slowly varying ocean current: hold (0, 0) at heading 0.5 rad while
# the water moves at ~0.14 m/s, its speed +/-30 % and direction +/-0.3 rad over 200 s.
name: realistic-station-keeping-long
description: >
  Hold (0, 0, 0.5 rad) from (3, -2, 0) at rest; current (0.1, 0.1) m/s NED varying slowly;
  2000 s; |tau| <= [8, 4, 2.5] (reverse surge 4 N).
duration: 2000.0
metrics:
  ss_window: [1000.0, 2000.0]
control_rate_hz: 50.0
physics_rate_hz: 1000.0
current:
  velocity_ned: [0.1, 0.1]
  magnitude_variation: 0.3
  direction_variation: 0.3
  period: 200.0
actuator_limits:
  tau_max: [8.0, 4.0, 2.5]
  tau_min: [-4.0, -4.0, -2.5]
initial:
  eta: [3.0, -2.0, 0.0]
trajectory:
  type: station_keeping
  position: [0.0, 0.0]
  heading: 0.5
controllers:
  - type: nn
    name: nn_default
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    nu_max: [0.5, 0.3, 0.3]
  - type: nn
    name: nn_paper38
    nu_max: [0.5, 0.3, 0.3]
    learning_law: paper38
    regressor_damping: linear
    regressor_bias: none
    box: none
  - type: smc
    name: smc
    boundary_layer: 0.05
    nominal:
      parameters: skjetne2004
