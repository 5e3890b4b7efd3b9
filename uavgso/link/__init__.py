"""The ground station's MAVLink: connection strings, the link to an autopilot, the mission protocol
client (the vehicle side, the fake autopilot, is :mod:`uavgso.sim`).

MAVLink 2 is required (MAVLink 1 frames cannot carry ``mission_type``, so fence and rally would be
lost), and pymavlink reads ``MAVLINK20`` once, when it is first imported: it is set here, before any
module of this package imports pymavlink. Sub-modules are imported on use, not here, so that
``import uavgso.link`` stays cheap.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")
