# Default asvpilot service configuration: the realistic-circle controller against the bundled
# SITL (or an ArduPilot Rover omni boat in MANUAL) on UDP 14550. Every key, its unit and
# default: `asvpilot --config-reference` (docs/config.md in the source). Autopilot settings:
# ardupilot-rover-boat.parm beside this file, `asvpilot --check`.
link:
  connect: udp:127.0.0.1:14550     # listen where a GCS would; the SITL / autopilot sends here
  sysid: 255                       # ArduPilot accepts RC overrides only from MAV_GCS_SYSID
  compid: 191                      # MAV_COMP_ID_ONBOARD_COMPUTER
  vehicle_sysid: 1
  vehicle_compid: 1
  stream_hz: 50.0
control:
  rate_hz: 50.0
  schedule: fixed
  trajectory_start: absolute
  restart_on_resume: true
  trajectory:
    type: circle
    radius: 10.0
    omega: 0.05
  controller:                      # the default NN: only the gains (docs/results.md)
    type: nn
    name: nn
    k: [3.0, 3.0, 0.3]
    K_c: 8.0
    Gamma: 1.0
    nu_max: [1.0, 0.5, 0.4]
encoder:
  type: rc_override
  force_max: [8.0, 4.0, 2.5]       # N, N, N m at a full-scale command
  rc_channels: {surge: 3, sway: 4, yaw: 1}
safety:
  stale_timeout_s: 0.5
  heartbeat_timeout_s: 3.0
  vehicle_timeout_s: 30.0
  arm: false                       # wait for the operator to arm...
  set_manual: false                # ...and to select MANUAL
log:
  run_dir: runs/service
  tlog: true
