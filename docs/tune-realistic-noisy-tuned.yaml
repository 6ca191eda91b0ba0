# asvpilot-sim tune config/tune/realistic-noisy.yaml: 5 generations x 8 candidates per controller
# paste into a scenario's or the service's controllers
controllers:
- type: smc
  name: smc_tuned
  boundary_layer: 0.1662515398118665
  nominal: {parameters: skjetne2004}
  L: [1.7307211792355062, 1.214617033256831, 12.629409569662721]
  K: 0.04298195520011584
- type: pid
  name: pid_tuned
  K_P: [66.21962102341348, 63.40017201337367, 48.06642277373778]
  K_D: [37.40453433761882, 11.403648508100202, 0.6334008117119655]
  K_I: [9.164452982448065, 6.354491779716534, 1.8511739135354575]
- type: pid
  name: pid_pp_tuned
  tuning: pole_placement
  bandwidth: [0.9385213826718845, 0.8483019102854905, 2.10875954497518]
  nominal: {parameters: skjetne2004}
- type: nn
  name: nn_tuned
  k: [1.5072084475693113, 1.7272827209667634, 1.515391234510261]
  K_c: [5.311968632957824, 6.736460965819367, 3.8449443595217194]
  Gamma: 0.14885563519869685
  nu_max: [1.0, 0.5, 0.4]
  eps: 0.016147862124152382
