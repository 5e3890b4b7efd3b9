"""A lossy UDP relay on loopback, between a ground station and a vehicle: the independent check of how
transfers survive packet loss (the fake autopilot's own fault injection is the other).

The relay listens on a free 127.0.0.1 port for the ground station (which connects with
``udpout:127.0.0.1:PORT``) and forwards every datagram to the vehicle's UDP port, and the vehicle's
replies back to the last ground-station address it heard from. Each datagram is lost with the given
probability, decided per direction by its own stream of a seeded ``numpy.random.Generator`` (one
MAVLink message per datagram, as pymavlink and MAVSDK send them). The sequence of decisions is fixed
by the seed; which message meets which decision still depends on timing (heartbeats, retries).

It runs on one thread, started and stopped by the owner (or as a context manager); nothing it does
outlives :meth:`LossyUdpProxy.stop`.
"""

from __future__ import annotations

import logging
import selectors
import socket
import threading
from dataclasses import dataclass

import numpy as np

from ..errors import UsageError

log = logging.getLogger(__name__)

_MAX_DATAGRAM = 65535
_POLL_S = 0.05


@dataclass(slots=True)
class ProxyStats:
    """Datagrams forwarded and lost, per direction (up: ground station to vehicle)."""

    up_forwarded: int = 0
    up_lost: int = 0
    down_forwarded: int = 0
    down_lost: int = 0


class LossyUdpProxy:
    """Relay between a ground station and the vehicle listening on ``127.0.0.1:vehicle_port``, losing
    a fraction ``loss_up`` of the datagrams going to the vehicle and ``loss_down`` of those coming back."""

    def __init__(self, vehicle_port: int, *, loss_up: float, loss_down: float, rng: np.random.Generator,
                 host: str = "127.0.0.1") -> None:
        for name, value in (("loss_up", loss_up), ("loss_down", loss_down)):
            if not 0.0 <= value <= 1.0:
                raise UsageError(f"{name} must be a fraction in 0..1, got {value}")
        if not 1 <= vehicle_port <= 65535:
            raise UsageError(f"vehicle port {vehicle_port} is out of range 1..65535")
        self.loss_up, self.loss_down = loss_up, loss_down
        self.stats = ProxyStats()
        up, down = rng.spawn(2)
        self._rng_up, self._rng_down = up, down
        self._vehicle = (host, vehicle_port)
        self._gcs_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._gcs_side.bind((host, 0))
        self._vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_side.bind((host, 0))
        self._gcs: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        """The port the ground station sends to (``udpout:127.0.0.1:PORT``)."""
        return self._gcs_side.getsockname()[1]

    @property
    def gcs_address(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def start(self) -> "LossyUdpProxy":
        self._thread = threading.Thread(target=self._loop, name="uavgso-lossy-proxy", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop relaying and close both sockets; idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._gcs_side.close()
        self._vehicle_side.close()

    def __enter__(self) -> "LossyUdpProxy":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _loop(self) -> None:
        with selectors.DefaultSelector() as selector:
            selector.register(self._gcs_side, selectors.EVENT_READ, self._from_gcs)
            selector.register(self._vehicle_side, selectors.EVENT_READ, self._from_vehicle)
            while not self._stop.is_set():
                for key, _ in selector.select(_POLL_S):
                    try:
                        key.data()
                    except OSError as exc:  # e.g. ICMP port unreachable while the vehicle is not up yet
                        log.debug("lossy proxy: %s", exc)

    def _from_gcs(self) -> None:
        data, self._gcs = self._gcs_side.recvfrom(_MAX_DATAGRAM)
        if self._rng_up.random() < self.loss_up:
            self.stats.up_lost += 1
            return
        self.stats.up_forwarded += 1
        self._vehicle_side.sendto(data, self._vehicle)

    def _from_vehicle(self) -> None:
        data = self._vehicle_side.recv(_MAX_DATAGRAM)
        if self._gcs is None:
            return
        if self._rng_down.random() < self.loss_down:
            self.stats.down_lost += 1
            return
        self.stats.down_forwarded += 1
        self._gcs_side.sendto(data, self._gcs)
