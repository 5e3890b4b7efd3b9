"""One list (mission, fence or rally) over the MAVLink mission protocol, on a link that loses messages:
the upload and download state machines, their timing, whole-transfer restarts when the vehicle
abandons a transfer, and the settling of a lost final MISSION_ACK by reading the list back.

Only the messages of the mission protocol are used (no custom messages). Timing
(:class:`RetryPolicy`; the MAVLink dev guide's and QGC's 1.5 s / 0.25 s / 5 retries):

* **Resends.** MISSION_COUNT goes out again every ``2 * item_timeout_s`` until the vehicle asks for the
  first item. Each item the vehicle asks for is answered, and sent once more ``item_timeout_s`` later
  unless the vehicle asked for another one meanwhile; once only, since MAVSDK restarts its re-request
  timer on every item it receives, even one it did not ask for, so a steady stream would stall it. A
  vehicle ignores an item it did not ask for (PX4, MAVSDK), asks again (the fake) or NACKs it with
  INVALID_SEQUENCE without ending the transfer (ArduPilot). A download sends MISSION_REQUEST_LIST, then
  each MISSION_REQUEST_INT, again every ``item_timeout_s`` until answered, and its closing ACK three times.
* **Abandoned transfers.** A vehicle gives up an upload it hears nothing useful in for a while (MAVSDK
  after 5 requests 0.5 s apart, PX4 after 5 s with "Operation timeout", ArduPilot after 8 s with
  OPERATION_CANCELLED) and then stays silent. So after ``request_timeout_s`` without any message of the
  transfer, or after an OPERATION_CANCELLED or a generic ERROR ack, MISSION_COUNT goes out again. A
  vehicle that had given up starts over (it asks for item 0: a *restart*, at most ``max_restarts``); one
  still in the transfer ignores it (MAVSDK), refuses it as busy without ending the transfer (PX4: a
  generic ERROR ack) or starts over too (ArduPilot, the fake). A download whose vehicle stays silent for
  twice ``request_timeout_s`` starts over with MISSION_REQUEST_LIST (PX4 and MAVSDK serve items only in
  order from a fresh request list).
* **Lost final ACK.** Once the vehicle has asked for the last item, it is sent again every
  ``item_timeout_s``: PX4 answers a repeated last item with its ACK again, ArduPilot (no longer
  receiving) with a generic ERROR, MAVSDK not at all. An ERROR there, or ``request_timeout_s`` of silence,
  settles the upload by downloading the list and comparing it (in the form the autopilot stores it): equal
  means accepted, anything else restarts the upload.
* **Busy or not ready.** A generic ERROR in answer to MISSION_COUNT (PX4: another transfer still open,
  e.g. a download whose final ACK was lost) and ArduPilot's NO_SPACE with "Only 0 items are supported"
  (its mission store, for about 2 s after boot) are asked again every 0.5 s for up to ``startup_wait_s``.
* **Bounds.** A transfer fails when the vehicle makes no progress for ``request_timeout_s * (1 +
  max_retries)`` (9 s; a silent vehicle), when it abandons more than ``max_restarts`` attempts, or when
  the whole transfer exceeds its time budget, which grows with the item count
  (:meth:`RetryPolicy.budget_s`). Any other error MISSION_ACK aborts at once with a
  :class:`MissionAckError` naming the MAV_MISSION_RESULT and quoting the vehicle's STATUSTEXTs.

An upload either ends ACCEPTED (or read back equal) or raises: a partial upload is never reported as
success. A failed upload's error says how far it got (``items_sent``), so that the caller can say what
the vehicle holds.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from ..autopilot.profiles import profile_for
from ..errors import TransferError, UsageError
from ..mission.items import MavMissionResult, MissionItem, MissionType
from .connection import Connection
from .endpoint import Message
from .messages import describe_result, item_from_message, item_int_fields, type_name
from .verify import FieldDiff, diff_items, summarize

log = logging.getLogger(__name__)

#: (mission_type, items done, items in total), called as a transfer advances.
ProgressFn = Callable[[MissionType, int, int], None]

_STATUSTEXT_GRACE_S = 0.15  # a vehicle's STATUSTEXT explaining a refusal may trail its MISSION_ACK
_STORE_NOT_READY = re.compile(r"Only 0 items are supported")  # ArduPilot right after boot
_BUSY_RETRY_S = 0.5
_POLL_S = 0.05  # how often the state machines look at their clocks
_FINAL_ACK_COPIES = 3  # a download's closing ACK has no answer: send it more than once on a lossy link


@dataclass(frozen=True, slots=True)
class RetryPolicy:
    """Timeouts, retries and budgets of the mission protocol (see the module docstring)."""

    request_timeout_s: float = 1.5
    item_timeout_s: float = 0.25
    max_retries: int = 5
    startup_wait_s: float = 15.0
    max_restarts: int = 4
    item_budget_s: float = 1.0

    def __post_init__(self) -> None:
        if not (self.request_timeout_s > 0 and self.item_timeout_s > 0 and self.item_budget_s > 0):
            raise UsageError("retry policy timeouts must be > 0")
        if self.max_retries < 0 or self.max_restarts < 0:
            raise UsageError("retry policy max_retries and max_restarts must be >= 0")
        if not self.startup_wait_s >= 0:
            raise UsageError("retry policy startup_wait_s must be >= 0")

    @property
    def give_up_after_s(self) -> float:
        """How long a vehicle that makes no progress is waited for before a transfer fails."""
        return self.request_timeout_s * (1 + self.max_retries)

    def budget_s(self, count: int) -> float:
        """The longest one transfer of ``count`` items may take, restarts and read-backs included."""
        return self.give_up_after_s * (1 + self.max_restarts) + self.item_budget_s * count


@dataclass(frozen=True, slots=True)
class TransferReport:
    """What one completed transfer did: items moved, time taken, messages resent, vehicle STATUSTEXTs,
    whole-transfer restarts, and whether a lost final ACK was settled by reading the list back."""

    mission_type: MissionType
    count: int
    elapsed_s: float
    resends: int
    statustexts: tuple[str, ...] = ()
    restarts: int = 0
    read_back: bool = False


class MissionAckError(TransferError):
    """The vehicle answered with an error MISSION_ACK (exit 4); ``result`` is the MAV_MISSION_RESULT."""

    def __init__(self, message: str, *, result: int, mission_type: int, statustexts: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.result = result
        self.mission_type = mission_type
        self.statustexts = tuple(statustexts)


def with_context(exc: TransferError, prefix: str = "", suffix: str = "") -> TransferError:
    """The same error with context around its message (its class and attributes kept)."""
    if isinstance(exc, MissionAckError):
        new: TransferError = MissionAckError(prefix + str(exc) + suffix, result=exc.result,
                                             mission_type=exc.mission_type, statustexts=exc.statustexts)
    else:
        new = type(exc)(prefix + str(exc) + suffix)
    for name, value in vars(exc).items():
        if name not in ("result", "mission_type", "statustexts"):
            setattr(new, name, value)
    return new


def _failed(exc: TransferError, items_sent: int) -> TransferError:
    """Mark an upload's error with how many distinct items the vehicle had asked for and been sent (in its
    furthest attempt)."""
    exc.items_sent = items_sent  # type: ignore[attr-defined]
    return exc


def from_vehicle_to_us(conn: Connection, msg: Message, mission_type: int | None) -> bool:
    """Whether a mission message is addressed to us (or broadcast) and of the transfer's mission type."""
    if getattr(msg, "target_system", 0) not in (0, conn.source_system):
        return False
    if getattr(msg, "target_component", 0) not in (0, conn.source_component):
        return False
    return mission_type is None or int(getattr(msg, "mission_type", 0)) == int(mission_type)


def check_link(conn: Connection) -> None:
    if not conn.is_open:
        raise TransferError(f"the link to the vehicle on {conn.address} went down")


def vehicle_said(conn: Connection, mark: int) -> str:
    """``; the vehicle said: A | B`` for the STATUSTEXTs since ``mark``, or ``""``."""
    said = conn.statustexts_since(mark)
    return f"; the vehicle said: {' | '.join(said)}" if said else ""


def timeout_error(conn: Connection, what: str, started: float, resends: int, mark: int) -> TransferError:
    text = f"{what} (gave up after {time.monotonic() - started:.1f} s, {resends} messages resent)"
    text += vehicle_said(conn, mark)
    hint = conn.link_diagnosis()
    if hint:
        text += f"; {hint}"
    return TransferError(text)


def ack_error(conn: Connection, msg: Message, action: str, mission_type: int, mark: int) -> MissionAckError:
    deadline = time.monotonic() + _STATUSTEXT_GRACE_S
    while not conn.statustexts_since(mark) and time.monotonic() < deadline:
        time.sleep(0.01)
    said = conn.statustexts_since(mark)
    text = f"the vehicle refused the {type_name(mission_type)} {action}: {describe_result(msg.type)}"
    text += vehicle_said(conn, mark)
    return MissionAckError(text, result=int(msg.type), mission_type=int(mission_type), statustexts=said)


def checked_items(items: Sequence[MissionItem], mission_type: MissionType) -> tuple[MissionItem, ...]:
    """The items with their mission_type set; UsageError unless seq counts 0..N-1 (N < 65536)."""
    checked = []
    for index, item in enumerate(items):
        if item.seq != index:
            raise UsageError(f"{type_name(mission_type)} item at position {index} has seq {item.seq}: "
                             "seq must count from 0 without gaps")
        if item.mission_type != mission_type:
            item = replace(item, mission_type=int(mission_type))
        checked.append(item)
    if len(checked) > 65535:
        raise UsageError(f"{len(checked)} {type_name(mission_type)} items do not fit in MAVLink's 16-bit count")
    return tuple(checked)


def read_back_diffs(conn: Connection, items: Sequence[MissionItem], mission_type: MissionType, *,
                    policy: RetryPolicy, on_progress: ProgressFn | None = None) -> list[FieldDiff]:
    """Download one list and compare it with ``items`` in the form the autopilot stores them
    (ArduPilot's home at seq 0 left out); [] when the vehicle holds exactly ``items``."""
    received = download_list(conn, mission_type, policy=policy, on_progress=on_progress)
    profile = profile_for(conn.autopilot)
    skip_home = mission_type == MissionType.MISSION and profile.home_item_at_seq0
    return diff_items(items, received, skip_home=skip_home, profile=profile)


# ---------------------------------------------------------------------------------------------- upload

_ACCEPTED, _UNCONFIRMED = "accepted", "unconfirmed"


class _Upload:
    """One upload of one list, with restarts; :meth:`run` returns when the vehicle accepted it, or when
    every item went out but no ACK settled it (then the caller reads the list back)."""

    def __init__(self, conn: Connection, items: tuple[MissionItem, ...], mission_type: MissionType,
                 policy: RetryPolicy, on_progress: ProgressFn | None) -> None:
        self.conn, self.items, self.mission_type, self.policy = conn, items, mission_type, policy
        self.on_progress = on_progress
        self.count, self.name = len(items), type_name(mission_type)
        self.started = time.monotonic()
        self.deadline = self.started + policy.budget_s(self.count)
        self.mark = conn.statustext_count()
        self.resends = 0
        self.restarts = 0
        self.last_error: Message | None = None  # the last generic ERROR ack, for the failure message
        self.busy: tuple[float, MissionAckError, str] | None = None  # since when, the answer, what to add
        self.reached = 0  # the most distinct items the vehicle got in any attempt (what it may have written)
        self._new_attempt()

    # -------------------------------------------------------------------- state
    def _new_attempt(self) -> None:
        now = time.monotonic()
        self.sent: set[int] = set()
        self.highest = -1  # the highest seq the vehicle asked for in this attempt (-1: none yet)
        self.probed = False  # MISSION_COUNT went out again while the vehicle was in the transfer
        self.count_due = True
        self.last_heard = self.last_progress = self.last_count = now
        self.next_nudge = now + self.policy.item_timeout_s

    @property
    def final(self) -> bool:
        """The vehicle asked for the last item (and got it): only its ACK is missing."""
        return self.count > 0 and self.count - 1 in self.sent

    # -------------------------------------------------------------------- sending
    def _send_count(self) -> None:
        self.conn.send("mission_count", target_system=self.conn.target_system,
                       target_component=self.conn.target_component, count=self.count, mission_type=self.mission_type)
        self.last_count = time.monotonic()

    def _send_item(self, seq: int) -> None:
        self.conn.send("mission_item_int", **item_int_fields(self.items[seq], self.conn.target_system,
                                                            self.conn.target_component, self.mission_type))

    def _probe(self) -> None:
        """MISSION_COUNT again in the middle of the transfer: a vehicle that gave up starts over."""
        self.probed = True
        self.resends += 1
        self._send_count()

    def restart(self, why: str) -> None:
        """Start the upload over (a new MISSION_COUNT), counted against ``max_restarts``."""
        self.restarts += 1
        if self.restarts > self.policy.max_restarts:
            raise self._error(f"the vehicle did not complete the {self.name} upload of {self.count} items in "
                              f"{self.restarts} attempts ({why})")
        log.info("upload %s: %s; starting over (restart %d)", self.name, why, self.restarts)
        self._new_attempt()
        self.resends += 1

    # -------------------------------------------------------------------- the loop
    def run(self) -> str:
        with self.conn.subscribe("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK") as sub:
            while True:
                check_link(self.conn)
                if self.count_due:
                    self.count_due = False
                    self._send_count()
                msg = sub.get(max(0.0, min(self.next_nudge - time.monotonic(), _POLL_S)))
                if msg is not None and from_vehicle_to_us(self.conn, msg, self.mission_type):
                    self.last_heard = time.monotonic()
                    outcome = self._handle(msg)
                    if outcome is not None:
                        return outcome
                outcome = self._on_time()
                if outcome is not None:
                    return outcome

    def _on_time(self) -> str | None:
        now = time.monotonic()
        policy = self.policy
        if now >= self.deadline:
            raise self._error(f"the {self.name} upload of {self.count} items did not finish within its time "
                              f"budget of {policy.budget_s(self.count):.0f} s")
        if self.busy is not None:
            since, exc, why = self.busy
            if now - since >= policy.startup_wait_s:
                raise _failed(with_context(exc, suffix="; " + why.format(wait=f"{policy.startup_wait_s:g} s")),
                              self.reached)
        elif now - self.last_progress >= policy.give_up_after_s:
            raise self._stalled()
        silent = now - self.last_heard >= policy.request_timeout_s
        if self.final and silent:
            return _UNCONFIRMED
        if self.highest < 0:
            if now - self.last_count >= (_BUSY_RETRY_S if self.busy else 2 * policy.item_timeout_s):
                self.resends += 1
                self._send_count()
        elif silent and now - self.last_count >= policy.request_timeout_s:
            log.info("upload %s: the vehicle fell silent at item %d; sending MISSION_COUNT again", self.name,
                     self.highest)
            self._probe()
        if now >= self.next_nudge:
            # One more copy of each answer (then quiet, for MAVSDK), but the last item until its ACK.
            self.next_nudge = now + policy.item_timeout_s if self.final else float("inf")
            if self.highest >= 0:
                self.resends += 1
                self._send_item(self.highest)
        return None

    def _handle(self, msg: Message) -> str | None:
        if msg.get_type() == "MISSION_ACK":
            return self._on_ack(msg)
        seq = int(msg.seq)
        if seq >= self.count:
            log.warning("upload %s: the vehicle asked for item %d of only %d; ignored", self.name, seq, self.count)
            return None
        if self.probed and seq == 0 and self.highest > 0:
            self.restart("it had given up the transfer")  # and started over on our MISSION_COUNT
            self.count_due = False
        self.probed = False
        self.busy = None
        if seq in self.sent:
            self.resends += 1
        self._send_item(seq)
        self.next_nudge = time.monotonic() + self.policy.item_timeout_s
        if seq not in self.sent or seq > self.highest:
            self.sent.add(seq)
            self.highest = max(self.highest, seq)
            self.reached = max(self.reached, len(self.sent))
            self.last_progress = time.monotonic()
            if self.on_progress is not None:
                self.on_progress(self.mission_type, len(self.sent), self.count)
        return None

    def _on_ack(self, msg: Message) -> str | None:
        result = int(msg.type)
        if result == MavMissionResult.ACCEPTED:
            if self.count == 0 or self.final:
                return _ACCEPTED
            log.warning("upload %s: ignoring an ACCEPTED ack before the last item was asked for (%d of %d "
                        "sent), probably from an earlier transfer", self.name, len(self.sent), self.count)
            return None
        if result == MavMissionResult.INVALID_SEQUENCE and self.count:
            log.debug("upload %s: the vehicle NACKed a repeated item; continuing", self.name)  # ArduPilot
            return None
        if result == MavMissionResult.OPERATION_CANCELLED and self.highest >= 0:
            self.restart("the vehicle cancelled it")  # ArduPilot's upload timeout
            return None
        if result == MavMissionResult.ERROR:
            return self._on_generic_error(msg)
        exc = ack_error(self.conn, msg, "upload", self.mission_type, self.mark)
        if (result == MavMissionResult.NO_SPACE and self.highest < 0 and self.conn.autopilot == "ardupilot"
                and any(_STORE_NOT_READY.search(text) for text in exc.statustexts)):
            self._busy(exc, "its mission store was still not ready after {wait} of retries (ArduPilot answers "
                            "so right after boot): wait and upload again")
            return None
        raise _failed(exc, self.reached)

    def _on_generic_error(self, msg: Message) -> str | None:
        """MAV_MISSION_ERROR: busy (PX4 with another transfer open), no transfer any more (after the
        vehicle gave up or completed), or a real failure; which one shows in what follows."""
        self.last_error = msg
        if self.final:
            return _UNCONFIRMED  # ArduPilot, no longer receiving: done (ACK lost) or given up: read back
        if self.highest < 0:
            self._busy(ack_error(self.conn, msg, "upload", self.mission_type, self.mark),
                       "the vehicle was still busy after {wait} of retries")
        elif time.monotonic() - self.last_count >= self.policy.request_timeout_s:
            self._probe()  # it may have dropped the transfer
        return None

    def _busy(self, exc: MissionAckError, why: str) -> None:
        if self.busy is None:
            self.busy = (time.monotonic(), exc, why)
            log.info("upload %s: the vehicle is busy or not ready (%s); asking again", self.name, exc)

    # -------------------------------------------------------------------- failures
    def _error(self, what: str) -> TransferError:
        exc = timeout_error(self.conn, what, self.started, self.resends, self.mark)
        if self.last_error is not None:
            exc = TransferError(f"{exc}; its last answer was {describe_result(self.last_error.type)}")
        return _failed(exc, self.reached)

    def _stalled(self) -> TransferError:
        if self.highest < 0:
            what = f"the vehicle did not answer the {self.name} upload (MISSION_COUNT with {self.count} items)"
        elif self.final:
            what = f"the vehicle did not confirm the {self.name} upload of {self.count} items"
        else:
            what = (f"the vehicle stopped asking for {self.name} items (it last asked for item {self.highest}, "
                    f"numbered from 0, of {self.count}): the upload is incomplete")
        return self._error(what)

    def report(self, read_back: bool) -> TransferReport:
        if self.on_progress is not None:
            self.on_progress(self.mission_type, self.count, self.count)
        elapsed = time.monotonic() - self.started
        log.info("uploaded %d %s items in %.2f s (%d resent, %d restarts%s)", self.count, self.name, elapsed,
                 self.resends, self.restarts, ", its final ACK settled by reading back" if read_back else "")
        return TransferReport(self.mission_type, self.count, elapsed, self.resends,
                              tuple(self.conn.statustexts_since(self.mark)), self.restarts, read_back)


def upload_list(conn: Connection, items: Sequence[MissionItem], mission_type: MissionType, *,
                policy: RetryPolicy, on_progress: ProgressFn | None = None) -> TransferReport:
    """Upload one list; returns once the vehicle ACCEPTED it or read back equal, raises TransferError
    otherwise (with ``items_sent``: how many distinct items the vehicle had asked for and got)."""
    mission_type = MissionType(mission_type)
    upload = _Upload(conn, checked_items(items, mission_type), mission_type, policy, on_progress)
    while True:
        if upload.run() == _ACCEPTED:
            return upload.report(read_back=False)
        log.info("upload %s: every item went out but no ACK came; reading the list back", upload.name)
        try:
            diffs = read_back_diffs(conn, upload.items, mission_type, policy=policy)
        except TransferError as exc:
            raise _failed(with_context(exc, prefix=f"the vehicle did not confirm the {upload.name} upload of "
                                                   f"{upload.count} items, and reading it back failed: "),
                          upload.count) from None
        if not diffs:
            return upload.report(read_back=True)
        upload.restart(f"it read back different: {summarize(diffs, 1)}")


# ---------------------------------------------------------------------------------------------- download

class _Download:
    """One download of one list, started over with MISSION_REQUEST_LIST when the vehicle falls silent."""

    def __init__(self, conn: Connection, mission_type: MissionType, policy: RetryPolicy,
                 on_progress: ProgressFn | None) -> None:
        self.conn, self.mission_type, self.policy, self.on_progress = conn, mission_type, policy, on_progress
        self.name = type_name(mission_type)
        self.started = time.monotonic()
        self.mark = conn.statustext_count()
        self.resends = 0
        self.restarts = 0
        self.last_progress = self.started  # restarts are not progress: a silent vehicle still fails in time
        self._new_attempt()

    def _new_attempt(self) -> None:
        now = time.monotonic()
        self.items: list[MissionItem] = []
        self.count: int | None = None
        self.last_heard = now
        self.next_nudge = now + self.policy.item_timeout_s

    @property
    def deadline(self) -> float:
        return self.started + self.policy.budget_s(self.count or 0)

    def _send_list(self) -> None:
        self.conn.send("mission_request_list", target_system=self.conn.target_system,
                       target_component=self.conn.target_component, mission_type=self.mission_type)

    def _send_request(self) -> None:
        self.conn.send("mission_request_int", target_system=self.conn.target_system,
                       target_component=self.conn.target_component, seq=len(self.items),
                       mission_type=self.mission_type)

    def _restart(self, why: str) -> None:
        self.restarts += 1
        if self.restarts > self.policy.max_restarts:
            raise self._error(f"the {self.name} download did not complete in {self.restarts} attempts ({why})")
        log.info("download %s: %s; starting over (restart %d)", self.name, why, self.restarts)
        self._new_attempt()
        self.resends += 1
        self._send_list()

    def run(self) -> tuple[MissionItem, ...]:
        with self.conn.subscribe("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK") as sub:
            self._send_list()
            while self.count is None or len(self.items) < self.count:
                check_link(self.conn)
                msg = sub.get(max(0.0, min(self.next_nudge, self.deadline) - time.monotonic()))
                if msg is not None and from_vehicle_to_us(self.conn, msg, self.mission_type):
                    self.last_heard = time.monotonic()
                    self._handle(msg)
                self._on_time()
            for _ in range(_FINAL_ACK_COPIES):
                self.conn.send("mission_ack", target_system=self.conn.target_system,
                               target_component=self.conn.target_component, type=MavMissionResult.ACCEPTED,
                               mission_type=self.mission_type)
        log.info("downloaded %d %s items in %.2f s (%d re-requested, %d restarts)", len(self.items), self.name,
                 time.monotonic() - self.started, self.resends, self.restarts)
        return tuple(self.items)

    def _handle(self, msg: Message) -> None:
        kind = msg.get_type()
        if kind == "MISSION_ACK":
            result = int(msg.type)
            if result == MavMissionResult.ERROR:
                # A late answer to the upload before (ArduPilot's to a repeated item), or PX4 losing track
                # of the sequence (then it falls silent, and the download starts over).
                log.debug("download %s: ignoring MAV_MISSION_ERROR", self.name)
            elif result == MavMissionResult.INVALID_SEQUENCE and self.count is not None:
                self._restart("it has fewer items than it said")  # the list changed under us
            elif result != MavMissionResult.ACCEPTED:
                raise ack_error(self.conn, msg, "download", self.mission_type, self.mark)
        elif kind == "MISSION_COUNT":
            if self.count is None:  # later ones answer our repeated REQUEST_LIST
                self.count = int(msg.count)
                log.debug("download %s: vehicle holds %d items", self.name, self.count)
                self._got_item_or_count()
        elif self.count is not None and int(msg.seq) == len(self.items):  # others are late duplicates
            self.items.append(replace(item_from_message(msg), mission_type=int(self.mission_type)))
            self._got_item_or_count()

    def _got_item_or_count(self) -> None:
        self.last_progress = time.monotonic()
        self.next_nudge = self.last_progress + self.policy.item_timeout_s
        assert self.count is not None
        if self.on_progress is not None:
            self.on_progress(self.mission_type, len(self.items), self.count)
        if len(self.items) < self.count:
            self._send_request()

    def _on_time(self) -> None:
        now = time.monotonic()
        if self.count is not None and len(self.items) == self.count:
            return
        if now >= self.deadline:
            raise self._error(f"the {self.name} download did not finish within its time budget of "
                              f"{self.policy.budget_s(self.count or 0):.0f} s")
        if now - self.last_progress >= self.policy.give_up_after_s:
            if self.count is None:
                what = f"the vehicle did not answer the {self.name} download request (MISSION_REQUEST_LIST)"
            else:
                what = f"the vehicle stopped sending {self.name} items at item {len(self.items)} of {self.count}"
            raise self._error(what)
        if self.count is not None and now - self.last_heard >= 2 * self.policy.request_timeout_s:
            self._restart(f"the vehicle went silent at item {len(self.items)} of {self.count}")
        elif now >= self.next_nudge:
            self.next_nudge = now + self.policy.item_timeout_s
            self.resends += 1
            if self.count is None:
                self._send_list()
            else:
                self._send_request()

    def _error(self, what: str) -> TransferError:
        return timeout_error(self.conn, what, self.started, self.resends, self.mark)


def download_list(conn: Connection, mission_type: MissionType = MissionType.MISSION, *,
                  policy: RetryPolicy = RetryPolicy(),
                  on_progress: ProgressFn | None = None) -> tuple[MissionItem, ...]:
    """Read one list from the vehicle, item by item, and end the transfer with MISSION_ACK(ACCEPTED)."""
    return _Download(conn, MissionType(mission_type), policy, on_progress).run()
