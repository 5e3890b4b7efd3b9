"""The vehicle side of the mission protocol, as the fake autopilot runs it (no I/O of its own).

It answers MISSION_COUNT by pulling the items one at a time (PX4 flavour with MISSION_REQUEST_INT,
ArduPilot flavour with legacy MISSION_REQUEST, as real ArduPilot does), answers an item it did not ask
for by asking again (PX4) or with MISSION_ACK(INVALID_SEQUENCE) that does not end the transfer
(ArduPilot), re-requests an item every ``item_timeout_s`` and gives up after ``give_up_s`` without
progress (PX4 flavour: with the STATUSTEXT "Operation timeout" and no ACK; ArduPilot flavour: with
MISSION_ACK(OPERATION_CANCELLED)), stores a list only once its last item arrived, each item in the form
the real autopilot stores it (``AutopilotProfile.stored``: ArduPilot's plain frames, centimetre
altitudes, dropped params...), and answers an item that comes after the upload ended as each autopilot
does: PX4 a repeated last item with its ACK again, ArduPilot any item with MISSION_ACK(ERROR), as it is
no longer receiving.
Downloads are served statelessly: any request for an existing seq gets that item as MISSION_ITEM_INT,
a request beyond the list gets MISSION_ACK(INVALID_SEQUENCE). It also handles MISSION_CLEAR_ALL (the
ArduPilot flavour, like ArduPilot, refuses MAV_MISSION_TYPE_ALL with UNSUPPORTED) and MISSION_SET_CURRENT.

Replies go through ``send(name, **fields)``; the fake puts its fault injection behind that.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from ..autopilot import mavlink as c
from ..autopilot.profiles import profile_for
from ..link.messages import item_from_message, item_int_fields, result_name, type_name
from ..mission.items import MavMissionResult, MissionItem, MissionType
from .faults import FaultConfig
from .vehicle_state import VehicleState

log = logging.getLogger(__name__)

SendFn = Callable[..., None]
Handler = Callable[[Any], None]
_LIST_TYPES = (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY)


@dataclass(slots=True)
class _Upload:
    """An upload in progress from one GCS."""

    partner: tuple[int, int]
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_request_s: float = 0.0
    last_progress_s: float = 0.0


class MissionServer:
    """Mission, fence and rally storage behind the MAVLink mission protocol, for one VehicleState."""

    def __init__(self, state: VehicleState, send: SendFn, faults: Callable[[], FaultConfig],
                 clock: Callable[[], float], *, item_timeout_s: float = 0.25, give_up_s: float = 5.0) -> None:
        self.state = state
        self._send = send
        self._faults = faults
        self._clock = clock
        self.item_timeout_s = item_timeout_s
        self.give_up_s = give_up_s
        self._store_form = profile_for(state.autopilot).stored
        self._upload: _Upload | None = None
        self._completed: tuple[tuple[int, int], int, int] | None = None  # partner, type, count

    def handlers(self) -> dict[str, Handler]:
        """The message types this server answers, for the fake's dispatch table."""
        return {
            "MISSION_COUNT": self.on_count,
            "MISSION_ITEM_INT": self.on_item,
            "MISSION_ITEM": self.on_item,
            "MISSION_REQUEST_LIST": self.on_request_list,
            "MISSION_REQUEST_INT": self.on_request,
            "MISSION_REQUEST": self.on_request,
            "MISSION_CLEAR_ALL": self.on_clear_all,
            "MISSION_SET_CURRENT": self.on_set_current,
            "MISSION_ACK": self.on_ack,
        }

    @property
    def uploading(self) -> bool:
        return self._upload is not None

    # ------------------------------------------------------------------------------------ replies
    def _ack(self, to: tuple[int, int], result: int, mission_type: int) -> None:
        self._send("mission_ack", target_system=to[0], target_component=to[1], type=int(result),
                   mission_type=int(mission_type))

    def statustext(self, text: str, severity: int = c.MAV_SEVERITY_ERROR) -> None:
        self._send("statustext", severity=severity, text=text.encode("utf-8")[:50])

    def _request(self, upload: _Upload) -> None:
        seq = len(upload.items)
        name = "mission_request" if self.state.autopilot == "ardupilot" else "mission_request_int"
        self._send(name, target_system=upload.partner[0], target_component=upload.partner[1], seq=seq,
                   mission_type=upload.mission_type)
        upload.last_request_s = self._clock()

    @staticmethod
    def _sender(msg: Any) -> tuple[int, int]:
        return msg.get_srcSystem(), msg.get_srcComponent()

    def _for_us(self, msg: Any) -> bool:
        return (getattr(msg, "target_system", 0) in (0, self.state.system_id)
                and getattr(msg, "target_component", 0) in (0, self.state.component_id))

    # ------------------------------------------------------------------------------------ upload
    def on_count(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        partner, mission_type, count = self._sender(msg), int(msg.mission_type), int(msg.count)
        if mission_type not in _LIST_TYPES:
            self._ack(partner, MavMissionResult.UNSUPPORTED, mission_type)
            return
        faults = self._faults()
        if faults.reject is not None:
            self.statustext(faults.reject_text or f"{type_name(mission_type)} upload refused: "
                                                   f"{result_name(faults.reject)}")
            self._ack(partner, faults.reject, mission_type)
            return
        if faults.max_items is not None and count > faults.max_items:
            self.statustext(f"Only {faults.max_items} items are supported")
            self._ack(partner, MavMissionResult.NO_SPACE, mission_type)
            return
        if count == 0:
            self._upload = None
            self.state.store(mission_type, ())
            self._ack(partner, MavMissionResult.ACCEPTED, mission_type)
            self._completed = (partner, mission_type, 0)
            return
        current = self._upload
        if (current is not None and current.partner == partner and current.mission_type == mission_type
                and current.count == count and not current.items):
            self._request(current)  # the GCS resent its COUNT: our first request was lost
            return
        now = self._clock()
        self._upload = _Upload(partner, mission_type, count, last_progress_s=now)
        log.debug("upload of %d %s items from %s started", count, type_name(mission_type), partner)
        self._request(self._upload)

    def on_item(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        partner, mission_type, seq = self._sender(msg), int(msg.mission_type), int(msg.seq)
        upload = self._upload
        if upload is None or upload.partner != partner or upload.mission_type != mission_type:
            done = self._completed
            if self.state.autopilot == "ardupilot":
                self._ack(partner, MavMissionResult.ERROR, mission_type)  # as ArduPilot: not receiving
            elif done is not None and done[0] == partner and done[1] == mission_type and seq == done[2] - 1:
                self._ack(partner, MavMissionResult.ACCEPTED, mission_type)  # our ACK was lost: repeat it
            else:
                log.debug("ignoring item %d from %s: no upload in progress", seq, partner)
            return
        if seq != len(upload.items):
            if self.state.autopilot == "ardupilot":
                # ArduPilot NACKs an unexpected item but keeps the transfer open (and re-asks on its timer).
                self._ack(partner, MavMissionResult.INVALID_SEQUENCE, mission_type)
            else:
                self._request(upload)  # PX4: not the one we asked for, ask again
            return
        upload.items.append(self._store_form(replace(item_from_message(msg), mission_type=mission_type)))
        upload.last_progress_s = self._clock()
        if len(upload.items) < upload.count:
            self._request(upload)
            return
        items = tuple(upload.items)
        if mission_type == MissionType.MISSION and self.state.home_at_seq0:
            items = (self.state.home_item(), *items[1:])  # ArduPilot overwrites seq 0 with home
        self.state.store(mission_type, items)
        self._upload = None
        self._completed = (partner, mission_type, upload.count)
        self._ack(partner, MavMissionResult.ACCEPTED, mission_type)
        log.debug("stored %d %s items", len(items), type_name(mission_type))

    def tick(self) -> None:
        """Re-request the awaited item on time; abandon an upload that stopped making progress."""
        upload = self._upload
        if upload is None:
            return
        now = self._clock()
        if now - upload.last_progress_s >= self.give_up_s:
            log.debug("upload of %s abandoned at item %d", type_name(upload.mission_type), len(upload.items))
            self._upload = None
            if self.state.autopilot == "ardupilot":
                self._ack(upload.partner, MavMissionResult.OPERATION_CANCELLED, upload.mission_type)
            else:
                self.statustext("Operation timeout")
        elif now - upload.last_request_s >= self.item_timeout_s:
            self._request(upload)

    # ------------------------------------------------------------------------------------ download
    def on_request_list(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        mission_type = int(msg.mission_type)
        if mission_type not in _LIST_TYPES:
            self._ack(self._sender(msg), MavMissionResult.UNSUPPORTED, mission_type)
            return
        count = max(0, len(self.state.readable_list(mission_type)) - self._faults().truncate_download)
        to = self._sender(msg)
        self._send("mission_count", target_system=to[0], target_component=to[1], count=count,
                   mission_type=mission_type)

    def on_request(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        to, mission_type, seq = self._sender(msg), int(msg.mission_type), int(msg.seq)
        items = self.state.readable_list(mission_type) if mission_type in _LIST_TYPES else ()
        if seq >= len(items):
            self._ack(to, MavMissionResult.INVALID_SEQUENCE, mission_type)
            return
        item = items[seq]
        if self._faults().tamper_seq == seq:
            item = replace(item, x=item.x + 1)
        current = int(mission_type == MissionType.MISSION and seq == self.state.current_seq)
        self._send("mission_item_int", **item_int_fields(replace(item, current=current), to[0], to[1], mission_type))

    def on_ack(self, msg: Any) -> None:
        log.debug("GCS sent MISSION_ACK %s for %s", result_name(msg.type), type_name(msg.mission_type))

    # ------------------------------------------------------------------------------------ clear, current
    def on_clear_all(self, msg: Any) -> None:
        if not self._for_us(msg):
            return
        to, mission_type = self._sender(msg), int(msg.mission_type)
        faults = self._faults()
        if faults.reject is not None:
            self.statustext(faults.reject_text or f"clear refused: {result_name(faults.reject)}")
            self._ack(to, faults.reject, mission_type)
            return
        if mission_type == MissionType.ALL and self.state.autopilot == "ardupilot":
            self._ack(to, MavMissionResult.UNSUPPORTED, mission_type)  # as ArduPilot 4.8 answers
            return
        if mission_type == MissionType.ALL:
            for kind in _LIST_TYPES:
                self.state.store(kind, ())
        elif mission_type in _LIST_TYPES:
            self.state.store(mission_type, ())
        else:
            self._ack(to, MavMissionResult.UNSUPPORTED, mission_type)
            return
        self._ack(to, MavMissionResult.ACCEPTED, mission_type)

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current mission item and announce it; False if there is no such item."""
        total = len(self.state.readable_list(MissionType.MISSION))
        if not 0 <= seq < total:
            self.statustext(f"Mission item {seq} does not exist ({total} items)")
            return False
        self.state.current_seq = seq
        self.send_current()
        return True

    def send_current(self) -> None:
        total = len(self.state.readable_list(MissionType.MISSION))
        self._send("mission_current", seq=self.state.current_seq, total=total)

    def on_set_current(self, msg: Any) -> None:
        if self._for_us(msg):
            self.set_current(int(msg.seq))
