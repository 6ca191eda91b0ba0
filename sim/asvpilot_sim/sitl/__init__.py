"""The MAVLink Cybership II SITL vehicle: ``asvpilot-sim sitl``.

- :mod:`.config`   the ``sitl:`` section of a plant or scenario file
- :mod:`.params`   the parameter table (PARAM_* protocol)
- :mod:`.vehicle`  what the vehicle does with each message, streams, setpoints, failsafes
- :mod:`.runner`   links, real-time and lockstep clocks, signals
"""
