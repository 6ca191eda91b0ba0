"""MAVLink link layer shared by the service and the SITL: connection strings, asyncio
transports that own their socket, and a per-link codec (pymavlink MAVLink 2) with counters."""
