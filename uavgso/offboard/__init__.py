"""Flying a planned trajectory: setpoints in the vehicle's local NED frame, streamed to PX4 OFFBOARD or
ArduPilot GUIDED through one of two backends (pymavlink via :class:`uavgso.link.connection.Connection`, or
MAVSDK 4), with a steady scheduler, a link watchdog and a safe stop; and flying an uploaded mission in AUTO.

Modules (flight-mode numbers are :mod:`uavgso.autopilot.modes`): ``frames`` (plan ENU <-> vehicle local NED), ``setpoints``
(sampling), ``scheduler`` (the monotonic-clock rate keeper), ``backend`` (the interface), the two
backends, ``streamer`` (the offboard sequence and its safety rules), ``report`` (tracking error and
clearance), ``flight`` (plan + backend -> report, as the CLI uses it), ``mission_flight`` (flying an
uploaded mission in AUTO, watched), ``auto_flight`` (plan -> flight path, compiled mission, corridor watch
and report: ``fly --mode auto``), ``corridor`` (the safety corridor), ``figure`` (planned vs flown tracks) and ``testing`` (helpers for tests and benchmarks).
Nothing here imports pymavlink or mavsdk at package import.
"""
