# The fair study with realistic sensing (issue 18): config/tune/realistic-circle-robust.yaml
# (same four controllers, ranges, budget, objective) with RTK-noise runs in training beside
# the noise-free ones. Tuned noise-free, every controller lost to its own preset under RTK
# noise (gains too stiff for a real boat's measurements); here a candidate pays for the
# thruster reversals noise makes it command. Training, 100 s each (10 runs):
#   - noise-free (as realistic-circle-robust): the nominal plant and the 4 corners of the
#     plant box (mass and damping x0.7 / x1.3, current up to 0.1 m/s) at 100 Hz, the nominal
#     plant at 50 Hz;
#   - RTK noise behind the estimator (realism-circle-rtk's sensor model: 2 cm, 0.5 deg,
#     2 cm/s, 0.2 deg/s; other seeds than any held-out set): the nominal plant at 100 and
#     50 Hz, the light corner (x0.7, where a thin layer chatters first) and the heavy corner
#     (x1.3) at 100 Hz.
# Held out: other plants, other references (lawnmower, the 2 s-blend square, figure-eight),
# and noise on references no run trains on (lawnmower, figure-eight) and on the circle's own
# 400 s run from its start.
#
#   nice -n 15 asvpilot-sim tune config/tune/realistic-noisy.yaml --out runs/tune-noisy --workers 2
#
name: realistic-noisy
description: the fair study trained on the plant box and the nominal plant, noise-free and with RTK noise behind the estimator
training:
  - name: plants-100hz
    scenarios: [../scenarios/realistic-circle.yaml]
    sweep: sweeps/realistic-circle-corners.yaml
    samples: 1
    overrides:
      duration: 100.0
      physics_rate_hz: 200.0
      initial.eta: [0.0, 10.0, 0.0]
      initial.nu: [0.5, 0.0, -0.05]
      current.velocity_ned: [0.0, 0.0]
  - name: nominal-50hz
    scenarios: [../scenarios/realistic-circle.yaml]
    overrides:
      duration: 100.0
      control_rate_hz: 50.0
      physics_rate_hz: 200.0
      initial.eta: [0.0, 10.0, 0.0]
      initial.nu: [0.5, 0.0, -0.05]
      current.velocity_ned: [0.0, 0.0]
  - name: rtk-100hz
    scenarios: [../scenarios/realism-circle-rtk.yaml]
    overrides:
      duration: 100.0
      physics_rate_hz: 200.0
      initial.eta: [0.0, 10.0, 0.0]
      initial.nu: [0.5, 0.0, -0.05]
      sensors.seed: 101
  - name: rtk-50hz
    scenarios: [../scenarios/realism-circle-rtk.yaml]
    overrides:
      duration: 100.0
      control_rate_hz: 50.0
      physics_rate_hz: 200.0
      initial.eta: [0.0, 10.0, 0.0]
      initial.nu: [0.5, 0.0, -0.05]
      sensors.seed: 102
  - name: rtk-light-100hz
    scenarios: [../scenarios/realism-circle-rtk.yaml]
    overrides:
      duration: 100.0
      physics_rate_hz: 200.0
      initial.eta: [0.0, 10.0, 0.0]
      initial.nu: [0.5, 0.0, -0.05]
      plant.mass_scale: 0.7
      plant.damping_scale: 0.7
      sensors.seed: 103
  - name: rtk-heavy-100hz
    scenarios: [../scenarios/realism-circle-rtk.yaml]
    overrides:
      duration: 100.0
      physics_rate_hz: 200.0
      initial.eta: [0.0, 10.0, 0.0]
      initial.nu: [0.5, 0.0, -0.05]
      plant.mass_scale: 1.3
      plant.damping_scale: 1.3
      sensors.seed: 104
evaluation:
  - name: mismatched
    sweep: ../sweeps/robustness.yaml
    samples: 8
    overrides: {physics_rate_hz: 200.0}
  - name: figure-eight
    scenarios: [../scenarios/realistic-figure-eight.yaml]
    overrides: {physics_rate_hz: 200.0}
  - name: lawnmower
    scenarios: [../scenarios/realistic-lawnmower.yaml]
    overrides: {physics_rate_hz: 200.0}
  - name: square
    scenarios: [../scenarios/realism-square.yaml]
    overrides: {physics_rate_hz: 200.0}
  - name: realistic-circle
    scenarios: [../scenarios/realistic-circle.yaml]
    overrides: {physics_rate_hz: 200.0}
  - name: rtk-circle
    scenarios: [../scenarios/realism-circle-rtk.yaml]
    overrides: {physics_rate_hz: 200.0}
  - name: rtk-lawnmower
    scenarios: [../scenarios/realism-lawnmower-rtk.yaml]
    overrides: {physics_rate_hz: 200.0}
  - name: rtk-figure-eight
    scenarios: [../scenarios/realism-figure-eight-rtk.yaml]
    overrides: {physics_rate_hz: 200.0}
generations: 5
population: 8
seed: 1
objective:
  error: rms_error_norm_ss
  tau_tv_weight: [0.01, 0.01, 0.01]
  divergence_penalty: 10.0
controllers:
  # realistic-circle's smc (exact nominal model on the nominal plant)
  - entry:
      type: smc
      name: smc
      boundary_layer: 0.05
      nominal: {parameters: skjetne2004}
    gains:
      boundary_layer: {range: [0.0005, 0.2], log: true}
      L[0]: {range: [0.2, 20.0], log: true}
      L[1]: {range: [0.5, 50.0], log: true}
      L[2]: {range: [0.5, 50.0], log: true}
      K: {range: [0.01, 1.0], log: true}
  # the robustness sweep's pid_tuned (gains from a 36-point grid)
  - entry:
      type: pid
      name: pid
      K_P: [20.0, 20.0, 5.0]
      K_D: [30.0, 30.0, 3.75]
      K_I: [3.0, 3.0, 0.75]
    gains:
      K_P[0]: {range: [2.0, 200.0], log: true}
      K_P[1]: {range: [2.0, 200.0], log: true}
      K_P[2]: {range: [0.5, 50.0], log: true}
      K_D[0]: {range: [3.0, 300.0], log: true}
      K_D[1]: {range: [3.0, 300.0], log: true}
      K_D[2]: {range: [0.4, 40.0], log: true}
      K_I[0]: {range: [0.3, 30.0], log: true}
      K_I[1]: {range: [0.3, 30.0], log: true}
      K_I[2]: {range: [0.08, 8.0], log: true}
  # realistic-circle's pid_tuned: pole placement on the nominal model (the closed-loop poles
  # are what is tuned)
  - entry:
      type: pid
      name: pid_pp
      tuning: pole_placement
      bandwidth: [0.5, 0.5, 0.5]
      nominal: {parameters: skjetne2004}
    gains:
      bandwidth[0]: {range: [0.05, 5.0], log: true}
      bandwidth[1]: {range: [0.05, 5.0], log: true}
      bandwidth[2]: {range: [0.05, 5.0], log: true}
  # realistic-circle's nn_default (`type: nn`, only the gains given)
  - entry:
      type: nn
      name: nn
      k: [3.0, 3.0, 0.3]
      K_c: 8.0
      Gamma: 1.0
      nu_max: [1.0, 0.5, 0.4]
    gains:
      k[0]: {range: [0.3, 30.0], log: true}
      k[1]: {range: [0.3, 30.0], log: true}
      k[2]: {range: [0.03, 3.0], log: true}
      K_c[0]: {range: [0.8, 80.0], log: true}
      K_c[1]: {range: [0.8, 80.0], log: true}
      K_c[2]: {range: [0.8, 80.0], log: true}
      Gamma: {range: [0.1, 10.0], log: true}
      eps: {range: [0.002, 0.2], log: true}
