"""A GCS-side MAVLink connection to one autopilot: heartbeat discovery, our own heartbeat, STATUSTEXT
capture, optional signing, and message subscriptions for the protocol clients.

Threads: one receive loop (the only reader of the link, it fans messages out to subscriptions) and one
heartbeat sender (1 Hz: MAVSDK drops a GCS after about 3 s of silence and PX4 sends no STATUSTEXT to a
link without a GCS heartbeat). Both stop in :meth:`Connection.close`. Nothing is process-global.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Iterable
from typing import Any

from ..autopilot import mavlink as c
from ..autopilot.profiles import PROFILES, profile_for
from ..errors import ConnectionTimeout, LinkError, UsageError
from ..mission.items import GeoPoint
from .address import ConnectionAddress, parse_address
from .endpoint import MavEndpoint, Message, frame_is_signed

log = logging.getLogger(__name__)

#: Unsigned messages a signing GCS still accepts, so that an unsigned vehicle is at least seen
#: (and the user told why nothing else gets through) instead of looking like no vehicle at all.
_UNSIGNED_ALLOWED = frozenset({0, 109})  # HEARTBEAT, RADIO_STATUS
_STATUSTEXT_KEEP = 500  # a long session keeps only the most recent STATUSTEXTs
#: How long a refused TCP connect is tried again (a SITL opening its ports), not the whole heartbeat timeout.
_CONNECT_RETRY_S = 1.0


class Subscription:
    """A queue of the vehicle's messages of some types, filled by the receive loop from the moment of
    subscribing (subscribe *before* sending a request, so that a fast reply cannot be missed)."""

    def __init__(self, owner: "Connection", types: Iterable[str]) -> None:
        self.types = frozenset(types)
        self._owner = owner
        self._queue: queue.SimpleQueue[Message] = queue.SimpleQueue()

    def put(self, msg: Message) -> None:
        self._queue.put(msg)

    def get(self, timeout_s: float) -> Message | None:
        """The next message, or None after ``timeout_s`` (or at once if the link has gone down)."""
        try:
            return self._queue.get(timeout=max(0.0, timeout_s))
        except queue.Empty:
            return None

    def close(self) -> None:
        self._owner._unsubscribe(self)

    def __enter__(self) -> "Subscription":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Connection:
    """A link to one autopilot, found by its HEARTBEAT (component 1, not a GCS).

    After :meth:`open` (or ``with Connection(...) as conn``) ``target_system``/``target_component``
    address the autopilot and ``autopilot`` is ``"px4"`` or ``"ardupilot"``: from HEARTBEAT.autopilot,
    unless given explicitly (needed for vehicles reporting MAV_AUTOPILOT_GENERIC, such as MAVSDK's
    server). With ``signing_key`` every message we send is signed and only correctly signed messages are
    accepted, except unsigned HEARTBEATs, which are let in to diagnose a vehicle that does not sign.
    """

    def __init__(self, address: str | ConnectionAddress, *, baud: int | None = None, source_system: int = 255,
                 source_component: int = c.MAV_COMP_ID_MISSIONPLANNER, heartbeat_timeout_s: float = 10.0,
                 autopilot: str | None = None, signing_key: bytes | None = None,
                 heartbeat_interval_s: float = 1.0) -> None:
        self.address = address if isinstance(address, ConnectionAddress) else parse_address(address, baud=baud)
        if not 1 <= source_system <= 255:
            raise UsageError(f"source system {source_system} is out of range 1..255")
        self._autopilot_override = profile_for(autopilot).name if autopilot is not None else None
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.heartbeat_interval_s = heartbeat_interval_s
        self.signing = signing_key is not None
        self._endpoint = MavEndpoint(self.address, source_system=source_system, source_component=source_component,
                                     signing_key=signing_key,
                                     allow_unsigned=(lambda msg_id: msg_id in _UNSIGNED_ALLOWED),
                                     connect_timeout_s=min(heartbeat_timeout_s, _CONNECT_RETRY_S))
        self.target_system = 0
        self.target_component = 0
        self.autopilot = ""
        self.vehicle_heartbeat: Message | None = None
        self.vehicle_signs: bool | None = None
        self._home: Message | None = None
        self._lock = threading.Lock()
        self._subscriptions: list[Subscription] = []
        self._statustexts: list[str] = []
        self._statustexts_dropped = 0
        self._found = threading.Event()
        self._home_event = threading.Event()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    @property
    def source_system(self) -> int:
        return self._endpoint.source_system

    @property
    def source_component(self) -> int:
        return self._endpoint.source_component

    @property
    def local_port(self) -> int | None:
        return self._endpoint.local_port

    @property
    def is_open(self) -> bool:
        """False once the link is closed or the peer has gone (TCP)."""
        return self._endpoint.is_open and not self._stop.is_set()

    # ------------------------------------------------------------------------------------ lifecycle
    def open(self) -> "Connection":
        """Open the link, start heartbeats and wait for the autopilot's HEARTBEAT (ConnectionTimeout).

        ``heartbeat_timeout_s`` bounds the whole of it. A host name that does not resolve fails at once
        (LinkError, exit 4), a TCP connect that is refused after 1 s of tries (ConnectionTimeout, exit 3).
        """
        if self._threads or self._stop.is_set():
            raise RuntimeError("a Connection can be opened once")
        deadline = time.monotonic() + self.heartbeat_timeout_s
        self._endpoint.open()
        self._start_thread(self._receive_loop, "rx")
        self._start_thread(self._heartbeat_loop, "heartbeat")
        try:
            if not self._found.wait(max(0.0, deadline - time.monotonic())):
                raise ConnectionTimeout(self._no_heartbeat_message())
            self.autopilot = self._pick_autopilot()
        except BaseException:
            self.close()
            raise
        log.info("connected to %s autopilot %d/%d on %s", self.autopilot, self.target_system,
                 self.target_component, self.address)
        return self

    def close(self) -> None:
        """Stop the threads and close the link; idempotent."""
        self._stop.set()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout=2.0)
        self._threads.clear()
        self._endpoint.close()

    def __enter__(self) -> "Connection":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _start_thread(self, target: Any, name: str) -> None:
        thread = threading.Thread(target=target, name=f"uavgso-link-{name}", daemon=True)
        self._threads.append(thread)
        thread.start()

    def _pick_autopilot(self) -> str:
        reported = int(self.vehicle_heartbeat.autopilot)
        detected = next((p.name for p in PROFILES.values() if p.mav_autopilot == reported), None)
        if self._autopilot_override is not None:
            if detected is not None and detected != self._autopilot_override:
                log.warning("the vehicle reports %s but %s was asked for; using %s", detected,
                            self._autopilot_override, self._autopilot_override)
            return self._autopilot_override
        if detected is not None:
            return detected
        name = c.AUTOPILOT_NAMES.get(reported, "unknown")
        raise UsageError(f"the vehicle reports autopilot type {reported} ({name}), which is neither PX4 nor "
                         "ArduPilot: pass --autopilot px4 or --autopilot ardupilot")

    def _no_heartbeat_message(self) -> str:
        where = {"udp_listen": "is the vehicle sending to this port?",
                 "udp_send": "is the vehicle listening on that port?",
                 "tcp_connect": "is the vehicle serving on that port?",
                 "tcp_listen": "did the vehicle connect to this port?",
                 "serial": "are the device and baud right?"}[self.address.kind]
        text = f"no heartbeat from an autopilot on {self.address} within {self.heartbeat_timeout_s:g} s ({where})"
        if self._endpoint.rejected_count:
            text += (f"; {self._endpoint.rejected_count} messages failed the signature check, "
                     "so the signing keys probably differ")
        return text

    # ------------------------------------------------------------------------------------ threads
    def _receive_loop(self) -> None:
        while not self._stop.is_set():
            msg = self._endpoint.recv(0.05)
            if msg is None:
                if not self._endpoint.is_open:
                    log.warning("link %s is down", self.address)
                    return
                continue
            self._dispatch(msg)

    def _heartbeat_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._endpoint.send("heartbeat", type=c.MAV_TYPE_GCS, autopilot=c.MAV_AUTOPILOT_INVALID,
                                    base_mode=0, custom_mode=0, system_status=c.MAV_STATE_ACTIVE)
            except LinkError:
                return
            self._stop.wait(self.heartbeat_interval_s)

    def _dispatch(self, msg: Message) -> None:
        kind = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "HEARTBEAT":
            self._on_heartbeat(msg, src)
        if not self._found.is_set() or src[0] != self.target_system:
            return
        if kind == "STATUSTEXT":
            self._on_statustext(msg)
        elif kind == "HOME_POSITION":
            self._home = msg
            self._home_event.set()
        if src[1] != self.target_component:
            return
        with self._lock:
            subscribers = [s for s in self._subscriptions if kind in s.types]
        for sub in subscribers:
            sub.put(msg)

    def _on_heartbeat(self, msg: Message, src: tuple[int, int]) -> None:
        if not self._found.is_set():
            if src[1] != c.MAV_COMP_ID_AUTOPILOT1 or msg.type == c.MAV_TYPE_GCS:
                return  # another GCS, a camera, a gimbal...: not the autopilot
            self.target_system, self.target_component = src
            self.vehicle_heartbeat = msg
            self.vehicle_signs = frame_is_signed(msg)
            self._found.set()
            return
        if src == (self.target_system, self.target_component):
            self.vehicle_heartbeat = msg
            self.vehicle_signs = frame_is_signed(msg)

    def _on_statustext(self, msg: Message) -> None:
        text = msg.text
        if isinstance(text, bytes):
            text = text.decode("utf-8", errors="replace")
        text = text.rstrip("\x00").strip()
        with self._lock:
            self._statustexts.append(text)
            if len(self._statustexts) > _STATUSTEXT_KEEP:
                drop = len(self._statustexts) - _STATUSTEXT_KEEP
                del self._statustexts[:drop]
                self._statustexts_dropped += drop
        level = logging.WARNING if msg.severity <= c.MAV_SEVERITY_WARNING else logging.INFO
        log.log(level, "vehicle says: %s", text)

    # ------------------------------------------------------------------------------------ public API
    def send(self, name: str, **fields: Any) -> None:
        """Send one message by its lower-case pymavlink name and field names."""
        self._endpoint.send(name, **fields)

    def subscribe(self, *types: str) -> Subscription:
        """Start queueing the autopilot's messages of these types (use as a context manager)."""
        sub = Subscription(self, types)
        with self._lock:
            self._subscriptions.append(sub)
        return sub

    def _unsubscribe(self, sub: Subscription) -> None:
        with self._lock:
            if sub in self._subscriptions:
                self._subscriptions.remove(sub)

    @property
    def statustexts(self) -> list[str]:
        """The STATUSTEXTs the vehicle sent since the link opened (the last 500), oldest first."""
        with self._lock:
            return list(self._statustexts)

    def statustext_count(self) -> int:
        """How many STATUSTEXTs arrived so far: a mark for :meth:`statustexts_since`."""
        with self._lock:
            return self._statustexts_dropped + len(self._statustexts)

    def statustexts_since(self, mark: int) -> list[str]:
        """The STATUSTEXTs received after ``statustext_count()`` returned ``mark`` (the most recent ones kept)."""
        with self._lock:
            return list(self._statustexts[max(0, mark - self._statustexts_dropped):])

    def link_diagnosis(self) -> str | None:
        """A plain-words reason why the vehicle may be ignoring us (signing mismatch), or None."""
        signing = self._endpoint.signing
        if not self.signing and self.vehicle_signs:
            return ("the vehicle signs its messages and probably ignores unsigned ones: "
                    "pass --signing-key with the vehicle's key")
        if self.signing and signing is not None and signing.badsig_count:
            return (f"{signing.badsig_count} messages from the vehicle failed the signature check: "
                    "the signing keys differ")
        if self.signing and self.vehicle_signs is False:
            return "the vehicle does not sign its messages, so it may not know the signing key"
        return None

    def request_stream(self, message_id: int, rate_hz: float) -> None:
        """Ask the vehicle to send a message at ``rate_hz`` (MAV_CMD_SET_MESSAGE_INTERVAL). ArduPilot streams
        nothing on a link until a ground station asks; PX4 accepts it too. Fire and forget: callers watch
        for the messages themselves."""
        self.send("command_long", target_system=self.target_system, target_component=self.target_component,
                  command=c.MAV_CMD_SET_MESSAGE_INTERVAL, confirmation=0, param1=message_id,
                  param2=1e6 / rate_hz, param3=0, param4=0, param5=0, param6=0, param7=0)

    def home_position(self, timeout_s: float = 1.0) -> GeoPoint | None:
        """The vehicle's home (HOME_POSITION; asked for with MAV_CMD_REQUEST_MESSAGE if none came yet)."""
        if self._home is None:
            self.send("command_long", target_system=self.target_system, target_component=self.target_component,
                      command=c.MAV_CMD_REQUEST_MESSAGE, confirmation=0, param1=c.MAVLINK_MSG_ID_HOME_POSITION,
                      param2=0, param3=0, param4=0, param5=0, param6=0, param7=0)
            self._home_event.wait(timeout_s)
        home = self._home
        if home is None:
            return None
        return GeoPoint(home.latitude / 1e7, home.longitude / 1e7, home.altitude / 1000.0)

