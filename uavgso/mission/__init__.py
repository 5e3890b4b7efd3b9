"""Mission items, the compiler from planned waypoints, the checks every item passes, and mission files
(what differs between autopilots is :mod:`uavgso.autopilot`)."""
