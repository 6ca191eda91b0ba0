# Two generations of 4 candidates per controller on tiny-circle: the tuner's plumbing.
name: tiny-tune
training:
  scenarios: [tiny-circle.yaml]
evaluation:
  sweep: tiny.yaml
  samples: 2
generations: 2
population: 4
controllers:
  - entry: {type: smc, name: smc, boundary_layer: 0.05}
    gains:
      boundary_layer: {range: [0.001, 0.5], log: true}
      L[0]: {range: [0.2, 5.0], log: true}
  - entry: {type: pid, name: pid, K_P: [20.0, 20.0, 5.0], K_D: [30.0, 30.0, 3.75], K_I: [3.0, 3.0, 0.75]}
    gains:
      K_P[0]: {range: [1.0, 100.0], log: true}
      K_D[0]: {range: [1.0, 100.0], log: true}
  - entry: {type: nn_as_specified, name: nn, k: [3.0, 3.0, 0.3], nu_max: [1.0, 0.5, 0.4]}
    gains:
      k[0]: {range: [0.3, 10.0], log: true}
      K_c[0]: {range: [1.0, 30.0], log: true}
