"""The simulated vehicle's parameter table, served over the MAVLink parameter protocol.

PARAM_SET stores a value and answers with PARAM_VALUE; PARAM_REQUEST_READ answers one (by name, or by
index in the sorted table); PARAM_REQUEST_LIST sends them all. Every value travels as REAL32.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..autopilot.mavlink import MAV_PARAM_TYPE_REAL32
from ..link.endpoint import Message

def _param_name(msg: Message) -> str:
    name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
    return name.rstrip("\x00")


class ParamServer:
    """The PARAM_* handlers for one table (``values`` is the vehicle's own dict, changed in place)."""

    def __init__(self, values: dict[str, float], send: Callable[..., None]) -> None:
        self.values = values
        self._send = send

    def handlers(self) -> dict[str, Callable[[Any], None]]:
        """The message types this server answers, for the fake's dispatch table."""
        return {"PARAM_SET": self.on_set, "PARAM_REQUEST_READ": self.on_read, "PARAM_REQUEST_LIST": self.on_list}

    def _param_value(self, name: str) -> None:
        names = sorted(self.values)
        self._send("param_value", param_id=name.encode("ascii"), param_value=float(self.values[name]),
                   param_type=MAV_PARAM_TYPE_REAL32, param_count=len(names), param_index=names.index(name))

    def on_set(self, msg: Message) -> None:
        name = _param_name(msg)
        self.values[name] = float(msg.param_value)
        self._param_value(name)

    def on_read(self, msg: Message) -> None:
        name = _param_name(msg)
        names = sorted(self.values)
        if not name and 0 <= int(msg.param_index) < len(names):
            name = names[int(msg.param_index)]
        if name in self.values:
            self._param_value(name)

    def on_list(self, _msg: Message) -> None:
        for name in sorted(self.values):
            self._param_value(name)

