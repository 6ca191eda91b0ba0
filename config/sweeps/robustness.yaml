# Robustness of realistic-circle (config/scenarios/realistic-circle.yaml, 400 s at 100 Hz):
# 1,000 samples of a plant that is not the one the controllers were tuned for. Masses and
# damping off by up to 30 %, a constant current up to 0.1 m/s from any direction, the start
# anywhere within 10 m of the base start with any heading. Every sample runs the NN as
# specified, the default NN (issue 13), the SMC and a tuned PID side by side. The SMC's
# nominal model stays the unperturbed Skjetne 2004 set, so here it is a model-based
# controller with a wrong model (unlike realistic-circle).
#
#   asvpilot-sim sweep config/sweeps/robustness.yaml --out runs/robustness
name: robustness
description: realistic-circle under mass/damping error, current and random initial pose
base: ../scenarios/realistic-circle.yaml
samples: 1000
seed: 2026
controllers:
  - type: nn_as_specified
    name: nn
    anti_windup: "off"
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    learning_law: paper38
    robust: tanh
    K_d: 0.5
    eps: 0.05
    nu_max: [1.0, 0.5, 0.4]
  # The default NN (issue 13): only the gains given, so every new option at its default
  # (feedback-only shaping, nonlinear damping and earth-bias columns, physical box).
  - type: nn
    name: nn_default
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    nu_max: [1.0, 0.5, 0.4]
  - type: smc
    name: smc
    boundary_layer: 0.05
  # Tuned on realistic-circle (nominal plant) from a 36-point grid, 0.032 m RMS there;
  # the paper's PID gains give metres of error on this hull.
  - type: pid
    name: pid_tuned
    K_P: [20.0, 20.0, 5.0]
    K_D: [30.0, 30.0, 3.75]
    K_I: [3.0, 3.0, 0.75]
parameters:
  plant.mass_scale: {uniform: [0.7, 1.3]}
  plant.damping_scale: {uniform: [0.7, 1.3]}
  current.speed: {uniform: [0.0, 0.1]}
  current.direction: {uniform: [-3.141592653589793, 3.141592653589793]}
  initial.distance: {uniform: [0.0, 10.0]}
  initial.bearing: {uniform: [-3.141592653589793, 3.141592653589793]}
  initial.eta[2]: {uniform: [-3.141592653589793, 3.141592653589793]}
