"""asvpilot_sim: the Cybership II plant, the offline scenario runner and (later) the SITL.

Installed under the import name ``asvpilot_sim`` (source folder ``sim/``) so it cannot collide
with other packages called ``sim``. It may import :mod:`asvpilot`; the reverse is forbidden.
"""
