"""Fault injection for the fake autopilot: lossy, duplicating, slow links and awkward vehicles.

Every random choice goes through the RNG passed in (``random.Random(seed)`` or a
``numpy.random.Generator``: both have ``random()`` and ``uniform(a, b)``), so a seed fixes the sequence
of decisions. (Which packet meets which decision still depends on thread timing, e.g. how many
heartbeats went out before a transfer; tests therefore assert outcomes, not exact packet counts.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from ..errors import UsageError
from ..mission.items import MavMissionResult


class Rng(Protocol):
    def random(self) -> float: ...

    def uniform(self, low: float, high: float) -> float: ...


@dataclass(frozen=True, slots=True)
class FaultConfig:
    """Switches for the fake autopilot's misbehaviour; the default is a perfect link and vehicle.

    drop_in / drop_out: fraction of packets lost on the way in / out (each independently);
    duplicate: fraction of sent packets sent twice; delay_s + a uniform 0..jitter_s: latency of each
    sent packet (jitter reorders them); reject: answer every upload and clear with this
    MAV_MISSION_RESULT (and a STATUSTEXT saying so); max_items: refuse longer lists with NO_SPACE
    and ArduPilot's "Only N items are supported"; tamper_seq: on download, that item comes back with
    x one unit (1e-7 deg) off; truncate_download: on download, report that many items fewer.
    """

    drop_in: float = 0.0
    drop_out: float = 0.0
    duplicate: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    reject: MavMissionResult | None = None
    reject_text: str | None = None
    max_items: int | None = None
    tamper_seq: int | None = None
    truncate_download: int = 0

    def __post_init__(self) -> None:
        for name in ("drop_in", "drop_out", "duplicate"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise UsageError(f"{name} must be a fraction in 0..1, got {value}")
        if self.delay_s < 0 or self.jitter_s < 0:
            raise UsageError("delay_s and jitter_s must not be negative")
        if self.max_items is not None and self.max_items < 0:
            raise UsageError(f"max_items must not be negative, got {self.max_items}")
        if self.truncate_download < 0:
            raise UsageError(f"truncate_download must not be negative, got {self.truncate_download}")
        if self.reject is not None and self.reject == MavMissionResult.ACCEPTED:
            raise UsageError("reject needs an error result, not ACCEPTED")

    @classmethod
    def lossy(cls, fraction: float) -> "FaultConfig":
        """The same loss each way."""
        return cls(drop_in=fraction, drop_out=fraction)


class PacketGate:
    """Decides, per packet, whether it is lost, and when each copy of a sent packet goes out."""

    def __init__(self, rng: Rng) -> None:
        self._rng = rng

    def lose_incoming(self, faults: FaultConfig) -> bool:
        return faults.drop_in > 0 and self._rng.random() < faults.drop_in

    def send_delays(self, faults: FaultConfig) -> list[float]:
        """Delays (seconds from now) of the copies to send: [] if lost, two entries if duplicated."""
        if faults.drop_out > 0 and self._rng.random() < faults.drop_out:
            return []
        copies = 2 if faults.duplicate > 0 and self._rng.random() < faults.duplicate else 1
        delays = []
        for _ in range(copies):
            jitter = self._rng.uniform(0.0, faults.jitter_s) if faults.jitter_s > 0 else 0.0
            delays.append(faults.delay_s + jitter)
        return delays
