# Field deployment example: companion computer wired to the autopilot's TELEM2 UART.
# ArduPilot side: ardupilot-rover-boat.parm beside this file (docs/ardupilot.md), plus
# SERIAL2_PROTOCOL=2 (MAVLink 2) and SERIAL2_BAUD=921; `asvpilot --check` verifies them.
# To make the ground station show the service's messages (docs/operator.md, "Identity"): set
# link.sysid to the vehicle's sysid (1) and MAV_GCS_SYSID (older: SYSID_MYGCS) to 1.
link:
  connect: /dev/ttyAMA0:921600
  sysid: 255
  compid: 191
  vehicle_sysid: 1
  vehicle_compid: 1
  signing_key_file: /etc/asvpilot/signing.key   # same key as the autopilot; never logged
  stream_hz: 25.0
control:
  rate_hz: 25.0
  schedule: fixed
  trajectory_start: relative       # run the pattern from wherever the boat is when armed
  restart_on_resume: true
  trajectory:
    type: lawnmower
    leg_length: 30.0
    spacing: 8.0
    legs: 4
    speed: 0.4
    blend_time: 10.0
  # The best configuration (type nn at its defaults: feedback-only command bound, nonlinear
  # damping and earth-bias regressor columns, physical parameter box, freeze anti-windup;
  # docs/results.md), with the command bound of this boat. `asvpilot` prints every key and
  # its source at start and writes them into metrics.json.
  controller:
    type: nn
    name: nn
    nu_max: [0.8, 0.4, 0.3]
encoder:
  type: rc_override
  force_max: [8.0, 4.0, 2.5]
safety:
  stale_timeout_s: 0.5
  heartbeat_timeout_s: 3.0
  vehicle_timeout_s: 120.0
  arm: false
  set_manual: false
log:
  run_dir: /var/lib/asvpilot/runs
  tlog: true
