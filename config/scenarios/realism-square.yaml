# A 20 m square at 0.4 m/s with 2 s corner blends: far beyond what Cybership II can turn
# (issue 18: NN 0.507 m vs SMC 0.315 m tracking it exactly). `reference: auto` (the default)
# puts the reference model in front of the controllers: they track the square the boat can
# fly (asvpilot/refmodel.py, docs/results.md).
name: realism-square
description: >
  20 m square, 0.4 m/s, 2 s corner blends, current 0.05 m/s east; start (-2, -2, 0) at rest;
  |tau| <= [8, 4, 2.5] (reverse surge 4 N); 50 Hz.
duration: 300.0
control_rate_hz: 50.0
physics_rate_hz: 1000.0
current:
  velocity_ned: [0.0, 0.05]
actuator_limits:
  tau_max: [8.0, 4.0, 2.5]
  tau_min: [-4.0, -4.0, -2.5]
initial:
  eta: [-2.0, -2.0, 0.0]
trajectory:
  type: waypoints
  points: [[0.0, 0.0], [20.0, 0.0], [20.0, 20.0], [0.0, 20.0], [0.0, 0.0]]
  speed: 0.4
  blend_time: 2.0
controllers:
  - type: nn
    name: nn
    # the bound of the kinematic law as these figures were measured (docs/results.md); the
    # default since is [1.0, 0.5, 0.4], as in the service (realism-circle-rtk: 0.00720 m)
    nu_max: null
  - type: smc
    name: smc
    boundary_layer: 0.05
    nominal:
      parameters: skjetne2004
  - type: smc
    name: smc_bl01    # the one knob of issue 18 (boundary layer 0.01): the stronger SMC
    boundary_layer: 0.01
    nominal:
      parameters: skjetne2004
  - type: pid
    name: pid_tuned
    tuning: pole_placement
    bandwidth: [0.5, 0.5, 0.5]
    nominal:
      parameters: skjetne2004
