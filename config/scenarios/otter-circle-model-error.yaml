# Otter USV on the circle in the 0.1 m/s current with a 30 % model error: the controller's
# initial weights are the nominal Otter model, the plant's masses and damping are 30 % larger.
name: otter-circle-model-error
description: Otter circle r = 10 m at 0.5 m/s, current 0.1 m/s; plant masses and damping x 1.3 against the nominal model.
duration: 300.0
control_rate_hz: 50.0
physics_rate_hz: 200.0
plant:
  parameters: otter
  mass_scale: 1.3
  damping_scale: 1.3
actuators:
  type: twin
current:
  velocity_ned: [0.0, 0.1]
initial:
  eta: [-2.0, 12.0, 0.0]
trajectory:
  type: circle
  radius: 10.0
  omega: 0.05
controllers:
  - type: una_nn
    name: una_nn
    w0_model: {parameters: otter}
  - type: una_nn
    name: una_nn_no_learning
    w0_model: {parameters: otter}
    learning: false
  - type: los_pid
    name: los_pid
    k_i: 0.5
