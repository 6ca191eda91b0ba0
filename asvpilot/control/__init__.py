"""Controllers: the paper's NN controller, its pieces, and the PID / SMC baselines.

One module per concept:

- :mod:`~asvpilot.control.kinematic`   body-frame error (5) and the kinematic law (13)
- :mod:`~asvpilot.control.regressor`   the regressor Y(xi) of (17)-(18), corrected
- :mod:`~asvpilot.control.learning`    the single-layer NN (22) and its learning laws
- :mod:`~asvpilot.control.robust`      the robust term gamma (26)
- :mod:`~asvpilot.control.nn`          the composed controller (21)
- :mod:`~asvpilot.control.pid`         PID baseline (39)
- :mod:`~asvpilot.control.smc`         sliding-mode baseline (40)
- :mod:`~asvpilot.control.underactuated`  hand-position NN controller for surge + yaw hulls
- :mod:`~asvpilot.control.los`         LOS + PID baseline for those hulls (ArduPilot-like)
- :mod:`~asvpilot.control.underactuated_factory`  their configs, the axes they need
- :mod:`~asvpilot.control.base`        step report, saturation, the controller protocol
- :mod:`~asvpilot.control.factory`     controller configs and construction from them
- :mod:`~asvpilot.control.xp`          the array namespaces: each law is written once and runs
  on floats (service, offline runner) and on (N,) arrays (the batch simulator); the module
  docstring says how a new law plugs in
"""

from asvpilot.control.base import Controller, Saturation, StepReport

__all__ = ["Controller", "Saturation", "StepReport"]
