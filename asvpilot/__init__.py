"""asvpilot: MAVLink bridge running the Pan, Lai, Yang & Wu (2015) NN tracking controller.

The service in this package never imports the simulator (``asvpilot_sim``): a companion
computer needs no plant. Pure, synchronous building blocks live in:

- :mod:`asvpilot.frames`      rotations, angle wrapping, NED <-> body
- :mod:`asvpilot.model`       3-DOF vessel model structure M, C(nu), D(nu) and parameter sets
- :mod:`asvpilot.trajectory`  reference generators
- :mod:`asvpilot.control`     kinematic law, regressor, NN learning laws, robust term,
                               the composed NN controller, PID and SMC baselines
- :mod:`asvpilot.config`      strict YAML loading into frozen dataclasses
"""

__version__ = "0.1.0"
