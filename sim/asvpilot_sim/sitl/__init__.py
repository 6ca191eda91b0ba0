"""The MAVLink Cybership II SITL vehicle: ``asvpilot-sim sitl``.

- :mod:`.config`     the ``sitl:`` section of a plant or scenario file
- :mod:`.plantfile`  reading a plant or scenario file for the SITL
- :mod:`.params`     the parameter table (PARAM_* protocol), FAST_BOOT for tests
- :mod:`.vehicle`    :class:`~.vehicle.SitlVehicle`, which ties the parts below together
- :mod:`.status`     identity, arming, mode, rejection counters
- :mod:`.link`       one link: codec, stream schedule, key
- :mod:`.telemetry`  every message the vehicle builds (and which one shows what is applied)
- :mod:`.streams`    stream rates and ArduPilot's answers to rate requests
- :mod:`.inbound`    received message id -> handler; :mod:`.commands` command id -> handler
- :mod:`.setpoints`  RC override, MANUAL_CONTROL, actuator control; failsafes
- :mod:`.boot`       boot text, pre-arm period, EKF origin delay
- :mod:`.routing`    forwarding between links (ArduPilot's rules)
- :mod:`.clock`      the injected wall clock
- :mod:`.runner`     links, real-time and lockstep clocks, signals
"""
