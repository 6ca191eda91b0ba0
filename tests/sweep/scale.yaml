# The client-scale check of issue 20: 1e5 samples x 2 controllers of tiny-circle (1 s).
#   /usr/bin/time -v asvpilot-sim sweep tests/sweep/scale.yaml --out runs/scale --in-process --no-plots
name: scale
base: tiny-circle.yaml
samples: 100000
seed: 11
controllers:
  - type: smc
    name: smc
    boundary_layer: 0.05
  - type: pid
    name: pid
    K_P: [20.0, 20.0, 5.0]
    K_D: [30.0, 30.0, 3.75]
    K_I: [3.0, 3.0, 0.75]
parameters:
  plant.mass_scale: {uniform: [0.7, 1.3]}
  plant.damping_scale: {uniform: [0.7, 1.3]}
  current.speed: {uniform: [0.0, 0.1]}
  current.direction: {uniform: [-3.14159, 3.14159]}
  initial.distance: {uniform: [0.0, 10.0]}
  initial.bearing: {uniform: [-3.14159, 3.14159]}
