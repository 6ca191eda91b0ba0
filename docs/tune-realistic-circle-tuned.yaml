# asvpilot-sim tune config/tune/realistic-circle.yaml: 5 generations x 8 candidates per controller
# paste into a scenario's or the service's controllers
controllers:
- type: smc
  name: smc_tuned
  boundary_layer: 0.0005957980473914457
  nominal: {parameters: skjetne2004}
  L: [0.2249386429499793, 24.23903902380061, 3.438404519157067]
- type: pid
  name: pid_tuned
  K_P: [184.24415803488193, 73.00276497704108, 16.323176277205842]
  K_D: [83.23601469338021, 100.81665553864013, 19.36555385352996]
  K_I: [29.84509530370127, 24.684921319452965, 5.5727487739915285]
- type: nn
  name: nn_tuned
  k: [28.851438231005993, 20.176884231728724, 2.9594895171457596]
  K_c: [0.8065073152035612, 19.431997126534988, 32.645650100813626]
  Gamma: 2.5987649516572717
  nu_max: [1.0, 0.5, 0.4]
