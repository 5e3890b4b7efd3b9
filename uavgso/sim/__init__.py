"""The vehicle side, for tests, the demo and benchmarks: the fake autopilot (MAVLink server, mission storage,
fault injection), the simulated airframe it can carry, and a lossy link to put between it and a ground station.

Nothing here is used by the ground-station code in :mod:`uavgso.link` or :mod:`uavgso.offboard`; it shares
only their wire layer (:mod:`uavgso.link.endpoint`, :mod:`uavgso.link.messages`).
"""
