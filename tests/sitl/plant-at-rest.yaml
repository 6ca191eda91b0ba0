# A calm plant for SITL tests: no disturbance, no current, starting at rest at (3, -2, 0.5).
name: test-plant
control_rate_hz: 50.0
actuator_limits:
  tau_max: [8.0, 4.0, 2.5]
  tau_min: [-4.0, -4.0, -2.5]
initial:
  eta: [3.0, -2.0, 0.5]
