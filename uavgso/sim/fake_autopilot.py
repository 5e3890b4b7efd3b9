"""A fake autopilot (sysid 1, compid 1) speaking real MAVLink over pymavlink, for tests and demos.

It sends HEARTBEAT (autopilot 12 for the ``px4`` flavour, 3 for ``ardupilot``), HOME_POSITION and
MISSION_CURRENT at 1 Hz, serves the mission protocol for mission, fence and rally
(:mod:`uavgso.sim.mission_server`), answers MAV_CMD_REQUEST_MESSAGE for HOME_POSITION and
MAV_CMD_DO_SET_MISSION_CURRENT, and misbehaves on request (:class:`~uavgso.sim.faults.FaultConfig`).
With a signing key it signs what it sends and, if ``require_signing``, drops unsigned messages.

Everything runs on one thread: receive, dispatch through a table (message type -> handler, and for
COMMAND_LONG, command id -> handler), timers, and sending delayed packets. Extending it into a
simulated vehicle means adding fields to :class:`~uavgso.sim.vehicle_state.VehicleState` and
handlers with :meth:`FakeAutopilot.add_handler` / :meth:`FakeAutopilot.add_command` (and periodic work
with :meth:`FakeAutopilot.add_periodic`); nothing else changes.

Use::

    with FakeAutopilot("px4", faults=FaultConfig.lossy(0.2), rng=random.Random(1)) as fake:
        with Connection(fake.gcs_address) as conn: ...
"""

from __future__ import annotations

import heapq
import itertools
import logging
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..autopilot import mavlink as c
from ..link.address import ConnectionAddress, parse_address
from ..link.endpoint import MavEndpoint, Message
from ..mission.items import GeoPoint
from .faults import FaultConfig, PacketGate, Rng
from .mission_server import MissionServer
from .vehicle_state import DEFAULT_HOME, VehicleState

log = logging.getLogger(__name__)

Handler = Callable[[Message], None]
#: A COMMAND_LONG handler returns the MAV_RESULT to put in the COMMAND_ACK.
CommandHandler = Callable[[Message], int]


@dataclass(slots=True)
class FakeStats:
    """Packet counters, for tests that want to see the faults at work."""

    received: int = 0
    lost_in: int = 0
    sent: int = 0
    lost_out: int = 0
    duplicated: int = 0


class FakeAutopilot:
    """A MAVLink vehicle on a thread (``start``/``stop``, or a context manager), or in the foreground
    (:meth:`run`). ``address`` is where it listens or sends; by default a free UDP port on loopback.
    """

    def __init__(self, autopilot: str = "px4", *, address: str | ConnectionAddress = "udpin:127.0.0.1:0",
                 faults: FaultConfig | None = None, rng: Rng | None = None, seed: int = 0,
                 signing_key: bytes | None = None, require_signing: bool = True, home: GeoPoint = DEFAULT_HOME,
                 system_id: int = 1, heartbeat_interval_s: float = 1.0, item_timeout_s: float = 0.25,
                 give_up_s: float = 5.0) -> None:
        self.state = VehicleState(autopilot=autopilot, system_id=system_id, home=home)
        self.address = address if isinstance(address, ConnectionAddress) else parse_address(address)
        self.faults = faults if faults is not None else FaultConfig()
        self.stats = FakeStats()
        self.heartbeat_interval_s = heartbeat_interval_s
        self._gate = PacketGate(rng if rng is not None else random.Random(seed))
        allow = None if (signing_key is None or require_signing) else (lambda _msg_id: True)
        self._endpoint = MavEndpoint(self.address, source_system=system_id, source_component=c.MAV_COMP_ID_AUTOPILOT1,
                                     signing_key=signing_key, allow_unsigned=allow)
        self.mission = MissionServer(self.state, self.send, lambda: self.faults, time.monotonic,
                                     item_timeout_s=item_timeout_s, give_up_s=give_up_s)
        self._handlers: dict[str, Handler] = dict(self.mission.handlers())
        self._handlers["COMMAND_LONG"] = self._on_command_long
        self._commands: dict[int, CommandHandler] = {
            c.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            c.MAV_CMD_DO_SET_MISSION_CURRENT: self._cmd_set_mission_current,
        }
        self._periodic: list[tuple[float, Callable[[], None]]] = [(heartbeat_interval_s, self._send_status)]
        self._next_due: list[float] = []
        self._delayed: list[tuple[float, int, Message]] = []
        self._order = itertools.count()
        self._peers: set[tuple[int, int]] = set()
        self._peer_marker: object = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------------------------ extension points
    def add_handler(self, msg_type: str, handler: Handler) -> None:
        """Handle (or re-handle) a message type, e.g. ``"SET_POSITION_TARGET_LOCAL_NED"``."""
        self._handlers[msg_type] = handler

    def add_command(self, command: int, handler: CommandHandler) -> CommandHandler | None:
        """Handle a COMMAND_LONG command id; the handler returns the MAV_RESULT for the COMMAND_ACK.

        Returns the handler it replaces (None if there was none), so that an extension can delegate to it.
        """
        previous = self._commands.get(command)
        self._commands[command] = handler
        return previous

    def add_periodic(self, interval_s: float, job: Callable[[], None]) -> None:
        """Run ``job`` on the fake's thread every ``interval_s`` (before start)."""
        self._periodic.append((interval_s, job))

    # ------------------------------------------------------------------------------------ lifecycle
    @property
    def port(self) -> int | None:
        """The local port (the one bound when the address asked for port 0)."""
        return self._endpoint.local_port

    @property
    def gcs_address(self) -> str:
        """The connection string a GCS on this machine uses to reach a listening fake."""
        if self.address.kind == "udp_listen":
            return f"udpout:127.0.0.1:{self.port}"
        if self.address.kind == "tcp_listen":
            return f"tcp:127.0.0.1:{self.port}"
        raise ValueError(f"the fake does not listen ({self.address}); the GCS must listen where it sends")

    @property
    def rejected_unsigned(self) -> int:
        """Messages dropped by the signature check."""
        return self._endpoint.rejected_count

    def start(self) -> "FakeAutopilot":
        """Open the link and run on a background thread."""
        self._endpoint.open()
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="uavgso-fake-autopilot", daemon=True)
        self._thread.start()
        log.info("fake %s autopilot on %s (port %s)", self.state.autopilot, self.address, self.port)
        return self

    def stop(self) -> None:
        """Stop the thread and close the link; idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._endpoint.close()

    def run(self, stop: threading.Event | None = None) -> None:
        """Run in the foreground until ``stop`` is set (or KeyboardInterrupt)."""
        if stop is not None:
            self._stop = stop
        self._endpoint.open()
        log.info("fake %s autopilot on %s (port %s)", self.state.autopilot, self.address, self.port)
        try:
            self._loop()
        finally:
            self._endpoint.close()

    def __enter__(self) -> "FakeAutopilot":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------------------------ the loop
    def _loop(self) -> None:
        now = time.monotonic()
        self._next_due = [now for _ in self._periodic]
        while not self._stop.is_set():
            msg = self._endpoint.recv(self._wait_s())
            if msg is not None:
                self._receive(msg)
            self._run_timers()
            if not self._endpoint.is_open and self.address.kind == "tcp_connect":
                log.warning("fake autopilot: link closed")
                return

    def _wait_s(self) -> float:
        deadline = min(self._next_due) if self._next_due else time.monotonic() + 0.05
        if self._delayed:
            deadline = min(deadline, self._delayed[0][0])
        return max(0.0, min(deadline - time.monotonic(), 0.02 if self.mission.uploading else 0.05))

    def _receive(self, msg: Message) -> None:
        if self._gate.lose_incoming(self.faults):
            self.stats.lost_in += 1
            return
        self.stats.received += 1
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        marker = self._endpoint.peer_marker
        if source not in self._peers or marker != self._peer_marker:
            # Greet a new peer (new ids, or a new address on a listening link) at once rather than at
            # the next 1 Hz heartbeat, so that a GCS finds the fake without waiting (a real vehicle
            # may take up to a second).
            self._peers.add(source)
            self._peer_marker = marker
            self._send_status()
        handler = self._handlers.get(msg.get_type())
        if handler is not None:
            handler(msg)

    def _run_timers(self) -> None:
        now = time.monotonic()
        for i, (interval, job) in enumerate(self._periodic):
            if now >= self._next_due[i]:
                self._next_due[i] = now + interval
                job()
        self.mission.tick()
        while self._delayed and self._delayed[0][0] <= time.monotonic():
            _, _, msg = heapq.heappop(self._delayed)
            self._write(msg)

    # ------------------------------------------------------------------------------------ sending
    def send(self, name: str, **fields: Any) -> None:
        """Send through the fault gate (lost, duplicated, delayed as configured)."""
        msg = self._endpoint.encode(name, **fields)
        delays = self._gate.send_delays(self.faults)
        if not delays:
            self.stats.lost_out += 1
            return
        self.stats.duplicated += len(delays) - 1
        now = time.monotonic()
        for delay in delays:
            if delay <= 0:
                self._write(msg)
            else:
                heapq.heappush(self._delayed, (now + delay, next(self._order), msg))

    def _write(self, msg: Message) -> None:
        self.stats.sent += 1
        self._endpoint.send_message(msg)

    def _send_status(self) -> None:
        s = self.state
        self.send("heartbeat", type=s.mav_type, autopilot=s.mav_autopilot, base_mode=s.base_mode,
                  custom_mode=s.custom_mode, system_status=s.system_status)
        self._send_home()
        self.mission.send_current()

    def _send_home(self) -> None:
        home, (x, y, z) = self.state.home, self.state.home_local_ned
        self.send("home_position", latitude=round(home.lat_deg * 1e7), longitude=round(home.lon_deg * 1e7),
                  altitude=round(home.alt_m * 1000), x=x, y=y, z=z, q=[1.0, 0.0, 0.0, 0.0],
                  approach_x=0.0, approach_y=0.0, approach_z=0.0, time_usec=self.state.time_boot_ms() * 1000)

    # ------------------------------------------------------------------------------------ commands
    def _on_command_long(self, msg: Message) -> None:
        if msg.target_system not in (0, self.state.system_id) or msg.target_component not in (0, self.state.component_id):
            return
        handler = self._commands.get(int(msg.command))
        result = handler(msg) if handler is not None else c.MAV_RESULT_UNSUPPORTED
        self.send("command_ack", command=int(msg.command), result=int(result),
                  target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent())

    def _cmd_request_message(self, msg: Message) -> int:
        if int(msg.param1) == c.MAVLINK_MSG_ID_HOME_POSITION:
            self._send_home()
            return c.MAV_RESULT_ACCEPTED
        return c.MAV_RESULT_UNSUPPORTED

    def _cmd_set_mission_current(self, msg: Message) -> int:
        return c.MAV_RESULT_ACCEPTED if self.mission.set_current(int(msg.param1)) else c.MAV_RESULT_DENIED
