"""One pymavlink link (UDP, TCP or serial): open it, send on it, receive from it, close it.

This is the only module that touches pymavlink's sockets. It wraps one ``mavutil`` connection object,
hides its quirks (a TCP peer closing the socket, BAD_DATA for rejected signatures, MAVLink 1 if the
process imported pymavlink before ``MAVLINK20`` was set) and serialises access to it with one lock:
packing a message and parsing one both touch the signing state, so they may not overlap.

It runs no thread of its own: its owner (a :class:`~uavgso.link.connection.Connection` or the fake
autopilot) calls :meth:`MavEndpoint.recv` from exactly one receive loop.
"""

from __future__ import annotations

import errno
import logging
import os
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

# MAVLINK20 is set by the package's __init__, which runs before this module.
from pymavlink import mavutil

from ..errors import ConnectionTimeout, LinkError
from .address import ConnectionAddress

log = logging.getLogger(__name__)

#: A decoded pymavlink message (``MAVLink_message`` subclass); typed loosely since pymavlink's classes
#: are generated per dialect.
Message = Any

_POLL_S = 0.05
_CONNECT_RETRY_S = 0.2


def frame_is_signed(msg: Message) -> bool:
    """Whether the frame carried a MAVLink 2 signature (valid or not; ``get_signed()`` says if it was valid)."""
    return bool(getattr(msg.get_header(), "incompat_flags", 0) & 0x01)


def _ensure_mavlink2() -> None:
    """Make pymavlink's current dialect the MAVLink 2 build (pymavlink keeps it in a module global)."""
    if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":
        log.warning("pymavlink was imported before MAVLINK20 was set; switching it to MAVLink 2")
        os.environ["MAVLINK20"] = "1"
        mavutil.set_dialect(mavutil.current_dialect)


class MavEndpoint:
    """A pymavlink connection with a send lock, a polling ``recv`` and signing set up from a key.

    ``allow_unsigned(msg_id)`` decides whether an unsigned (or badly signed) message is still accepted
    when a key is set; without it, once a key is set, only correctly signed messages get through.
    """

    def __init__(self, address: ConnectionAddress, *, source_system: int, source_component: int,
                 signing_key: bytes | None = None, allow_unsigned: Callable[[int], bool] | None = None,
                 link_id: int = 0, connect_timeout_s: float = 5.0) -> None:
        self.address = address
        self.source_system = source_system
        self.source_component = source_component
        self._signing_key = signing_key
        self._allow_unsigned = allow_unsigned
        self._link_id = link_id
        self._connect_timeout_s = connect_timeout_s
        self._master: Any = None
        self._lock = threading.Lock()
        self._peer_closed = False
        self.rejected_count = 0  # messages dropped by the signature check (pymavlink BAD_DATA)

    # ------------------------------------------------------------------------------------ lifecycle
    def _device(self) -> str:
        """pymavlink's device string, a host name replaced by its IPv4 address (pymavlink would otherwise
        swallow a failed lookup at every send, and the link would just look silent)."""
        address = self.address
        if address.kind == "serial":
            return address.device
        kind = socket.SOCK_STREAM if address.kind.startswith("tcp") else socket.SOCK_DGRAM
        try:
            found = socket.getaddrinfo(address.host, address.port, socket.AF_INET, kind)
        except socket.gaierror as exc:
            raise LinkError(f"cannot open {address}: the name lookup of {address.host!r} failed "
                            f"({exc.strerror})") from None
        return replace(address, host=found[0][4][0]).to_pymavlink()

    def open(self) -> None:
        """Open the socket or port. A host name is looked up once, here (a name that does not resolve
        fails at once, naming the lookup); a refused TCP connect is retried for ``connect_timeout_s``."""
        _ensure_mavlink2()
        device = self._device()
        kwargs: dict[str, Any] = dict(source_system=self.source_system, source_component=self.source_component,
                                      autoreconnect=False, retries=0)
        if self.address.kind == "serial":
            kwargs["baud"] = self.address.baud
        deadline = time.monotonic() + self._connect_timeout_s
        while True:
            try:
                self._master = mavutil.mavlink_connection(device, **kwargs)
                break
            except ImportError as exc:
                raise LinkError(f"cannot open {self.address}: {exc} (install pyserial for serial links)") from None
            except OSError as exc:
                reason = exc.strerror or str(exc)
                if self.address.kind != "tcp_connect":
                    raise LinkError(f"cannot open {self.address}: {reason}") from None
                if time.monotonic() + _CONNECT_RETRY_S >= deadline:
                    raise ConnectionTimeout(f"could not connect to {self.address}: {reason} (tried for "
                                            f"{self._connect_timeout_s:g} s; is the vehicle serving on that port?)"
                                            ) from None
                log.debug("connecting to %s: %s; trying again", self.address, reason)
                time.sleep(_CONNECT_RETRY_S)
        # A closed TCP peer makes pymavlink print and "reconnect" (a no-op without autoreconnect);
        # note it instead, so that the receive loop can stop.
        if self.address.kind == "tcp_connect":
            self._master.handle_eof = self._note_peer_closed
            self._master.handle_disconnect = self._note_peer_closed
        if self._signing_key is not None:
            allow = None
            if self._allow_unsigned is not None:
                check = self._allow_unsigned
                allow = lambda _mav, msg_id: bool(check(msg_id))  # noqa: E731
            self._master.setup_signing(self._signing_key, sign_outgoing=True, allow_unsigned_callback=allow,
                                       link_id=self._link_id)
        log.debug("opened %s as %d/%d", self.address, self.source_system, self.source_component)

    def close(self) -> None:
        """Close the socket or port; idempotent."""
        with self._lock:
            master, self._master = self._master, None
        if master is not None:
            try:
                master.close()
            except OSError as exc:
                log.debug("closing %s: %s", self.address, exc)

    @property
    def is_open(self) -> bool:
        return self._master is not None and not self._peer_closed

    @property
    def local_port(self) -> int | None:
        """The local UDP/TCP port (useful after binding port 0); None for serial."""
        master = self._master
        sock = getattr(master, "listen", None) or getattr(master, "port", None)
        if isinstance(sock, socket.socket):
            return sock.getsockname()[1]
        return None

    @property
    def peer_marker(self) -> object:
        """A value that changes when a new peer appears on a listening link (a new UDP source address,
        a newly accepted TCP client); None for links that do not listen."""
        master = self._master
        if master is None:
            return None
        if self.address.kind == "udp_listen":
            return len(getattr(master, "clients", ()))  # pymavlink only adds to it (no udp_timeout)
        if self.address.kind == "tcp_listen":
            return id(master.port) if master.port is not None else None
        return None

    @property
    def signing(self) -> Any:
        """pymavlink's signing state (counters ``goodsig_count``, ``badsig_count``, ``reject_count``...)."""
        return self._master.mav.signing if self._master is not None else None

    # ------------------------------------------------------------------------------------ sending
    def encode(self, name: str, **fields: Any) -> Message:
        """Build a message by its lower-case name and field names, e.g. ``encode("mission_count", ...)``."""
        master = self._master
        if master is None:
            raise LinkError(f"link {self.address} is closed")
        try:
            return getattr(master.mav, f"{name}_encode")(**fields)
        except AttributeError:
            raise ValueError(f"unknown MAVLink message {name!r}") from None

    def send_message(self, msg: Message) -> None:
        """Pack (and sign) a message and write it; a closed link raises LinkError."""
        with self._lock:
            if self._master is None:
                raise LinkError(f"link {self.address} is closed")
            self._master.mav.send(msg)

    def send(self, name: str, **fields: Any) -> Message:
        """Encode and send in one step; returns the message sent."""
        msg = self.encode(name, **fields)
        self.send_message(msg)
        return msg

    # ------------------------------------------------------------------------------------ receiving
    def recv(self, timeout_s: float) -> Message | None:
        """The next valid message, waiting up to ``timeout_s``; None on timeout or once the link is down.

        Messages that fail the signature check are counted in ``rejected_count`` and skipped.
        """
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            master = self._master
            if master is None or self._peer_closed:
                return None
            with self._lock:
                try:
                    msg = master.recv_msg()
                except OSError as exc:
                    log.warning("link %s failed: %s", self.address, exc.strerror or exc)
                    self._peer_closed = True
                    return None
            if msg is not None:
                if msg.get_type() == "BAD_DATA":
                    reason = getattr(msg, "reason", "")
                    if "signature" in str(reason).lower():
                        self.rejected_count += 1
                    log.debug("dropped bad data from %s: %s", self.address, reason)
                    continue
                return msg
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            if master.select(min(remaining, _POLL_S)) and self._stream_at_eof(master):
                self._on_stream_eof(master)

    def _note_peer_closed(self) -> None:
        if not self._peer_closed:
            log.warning("%s closed the connection", self.address)
        self._peer_closed = True

    def _stream_at_eof(self, master: Any) -> bool:
        """For TCP: whether a readable socket with nothing to parse is a closed one."""
        if self.address.kind not in ("tcp_connect", "tcp_listen"):
            return False
        sock = master.port
        if not isinstance(sock, socket.socket):
            return False
        try:
            return sock.recv(1, socket.MSG_PEEK) == b""
        except BlockingIOError:
            return False
        except OSError as exc:
            return exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK)

    def _on_stream_eof(self, master: Any) -> None:
        if self.address.kind == "tcp_listen":
            # Back to accepting a new client, as pymavlink itself does after a socket error.
            log.info("TCP client of %s disconnected", self.address)
            with self._lock:
                master.port.close()
                master.port = None
                master.fd = master.listen.fileno()
        else:
            self._note_peer_closed()
