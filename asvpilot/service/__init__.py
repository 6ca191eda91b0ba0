"""The asvpilot service: vehicle state from MAVLink, a deadline scheduler, an explicit safety
state machine, output encoders, run logs, the dashboard, and the asyncio runner that wires
them to a link."""
