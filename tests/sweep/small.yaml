# A short sweep for the tests: 3 s of realistic-figure-eight, every controller kind.
name: small
base: short-figure-eight.yaml
samples: 8
seed: 5
chunk_size: 3
controllers:
  - type: nn_as_specified
    name: nn
    nu_max: [1.0, 0.5, 0.4]
    learning_law: sigma
    sigma: 0.001
  - type: pid
    name: pid
  - type: smc
    name: smc
    boundary_layer: 0.05
parameters:
  plant.mass_scale: {uniform: [0.7, 1.3]}
  current.speed: {uniform: [0.0, 0.1]}
  current.direction: {uniform: [-3.14, 3.14]}
  initial.distance: {normal: [2.0, 1.0]}
  disturbance.seed: {choice: [1, 2, 3]}
  controllers.nn.K_c[0]: {grid: [6.0, 10.0]}
