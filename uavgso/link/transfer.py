"""The GCS side of the MAVLink mission protocol: upload, download, clear, set current; for the mission,
fence and rally lists alike (they differ only in ``mission_type``). And :func:`upload_plan`, which
uploads a MissionPlan and reads it back to verify it.

Timing (:class:`RetryPolicy`, MAVLink dev guide and QGC defaults). While we wait for the vehicle, a
*retry* is counted for each ``request_timeout_s`` (1.5 s) that passes without progress, and the
transfer fails after ``max_retries`` (5) of them in a row, so a silent vehicle fails a transfer within
``request_timeout_s * (1 + max_retries)`` = 9 s of the last progress. What is resent depends on who
drives:

* upload, before the first request: MISSION_COUNT, once per retry (the vehicle then drives, asking for
  each item and re-asking on its own timeout; we answer every MISSION_REQUEST_INT and legacy
  MISSION_REQUEST with MISSION_ITEM_INT, repeats included);
* upload, all items sent but no ACK yet: the last item, every ``item_timeout_s`` (0.25 s), since a
  vehicle that already accepted answers a repeated last item with its ACK again (PX4 does);
* download: MISSION_REQUEST_LIST and each MISSION_REQUEST_INT, every ``item_timeout_s``, for the
  item not yet received (requests are sequential, which every autopilot supports);
* clear and set-current: the command, once per retry.

Any error MISSION_ACK aborts with a :class:`MissionAckError` naming the MAV_MISSION_RESULT and quoting
the STATUSTEXTs the vehicle sent meanwhile. The exceptions are ArduPilot's INVALID_SEQUENCE during an
upload, which it sends for a repeated item without ending the transfer, and ArduPilot's NO_SPACE with
"Only 0 items are supported", which it answers for about 2 s after boot, until its mission store is
ready: that upload is started again every 0.5 s for up to ``startup_wait_s`` (15 s). A transfer either
completes (the vehicle's ACCEPTED for an upload) or raises: a partial upload is never reported as success.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from ..errors import TransferError, UsageError, VerificationError
from ..mission.items import GeoPoint, MavMissionResult, MissionItem, MissionPlan, MissionType
from ..mission.profiles import profile_for
from .connection import Connection
from .endpoint import Message
from .messages import describe_result, item_from_message, item_int_fields, type_name
from .verify import diff_items, summarize

log = logging.getLogger(__name__)

#: (mission_type, items done, items in total), called as a transfer advances.
ProgressFn = Callable[[MissionType, int, int], None]

_STATUSTEXT_GRACE_S = 0.15  # a vehicle's STATUSTEXT explaining a refusal may trail its MISSION_ACK
_STORE_NOT_READY = re.compile(r"Only 0 items are supported")  # ArduPilot right after boot
_STARTUP_RETRY_S = 0.5


@dataclass(frozen=True, slots=True)
class RetryPolicy:
    """Timeouts and retries of the mission protocol (see the module docstring for how they are used)."""

    request_timeout_s: float = 1.5
    item_timeout_s: float = 0.25
    max_retries: int = 5
    startup_wait_s: float = 15.0

    def __post_init__(self) -> None:
        if self.request_timeout_s <= 0 or self.item_timeout_s <= 0 or self.max_retries < 0:
            raise UsageError("retry policy timeouts must be > 0 and max_retries >= 0")
        if self.startup_wait_s < 0:
            raise UsageError("retry policy startup_wait_s must be >= 0")

    @property
    def give_up_after_s(self) -> float:
        """How long a silent vehicle is waited for, after the last progress, before a transfer fails."""
        return self.request_timeout_s * (1 + self.max_retries)


@dataclass(frozen=True, slots=True)
class TransferReport:
    """What one completed transfer did: items moved, time taken, messages resent, vehicle STATUSTEXTs."""

    mission_type: MissionType
    count: int
    elapsed_s: float
    resends: int
    statustexts: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class PlanUploadReport:
    """Result of :func:`upload_plan`: one report per uploaded list, and whether it was read back equal."""

    uploads: tuple[TransferReport, ...]
    verified: bool
    elapsed_s: float

    def count(self, mission_type: MissionType) -> int:
        return sum(r.count for r in self.uploads if r.mission_type == mission_type)


class MissionAckError(TransferError):
    """The vehicle answered with an error MISSION_ACK (exit 4); ``result`` is the MAV_MISSION_RESULT."""

    def __init__(self, message: str, *, result: int, mission_type: int, statustexts: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.result = result
        self.mission_type = mission_type
        self.statustexts = tuple(statustexts)


class _Timer:
    """Resend and retry timing for one phase of a transfer (see the module docstring)."""

    def __init__(self, policy: RetryPolicy) -> None:
        self.policy = policy
        self.retries = 0
        self.resends = 0
        self._resend: Callable[[], None] = lambda: None
        self._nudge_s: float | None = None
        self.progress()

    def prompt(self, resend: Callable[[], None], nudge_s: float | None) -> None:
        """What to resend from now on, and how often between retries (None: only once per retry)."""
        self._resend, self._nudge_s = resend, nudge_s
        self._next_nudge = time.monotonic() + nudge_s if nudge_s is not None else float("inf")

    def progress(self) -> None:
        now = time.monotonic()
        self.retries = 0
        self._window_end = now + self.policy.request_timeout_s
        self._next_nudge = now + self._nudge_s if self._nudge_s is not None else float("inf")

    def wait_s(self) -> float:
        return max(0.0, min(self._window_end, self._next_nudge) - time.monotonic())

    def tick(self) -> bool:
        """Resend if a timer ran out; False once the retries are used up."""
        now = time.monotonic()
        if now >= self._window_end:
            self.retries += 1
            if self.retries > self.policy.max_retries:
                return False
            self._window_end = now + self.policy.request_timeout_s
        elif now < self._next_nudge:
            return True
        self._next_nudge = now + self._nudge_s if self._nudge_s is not None else float("inf")
        self.resends += 1
        self._resend()
        return True


def _from_vehicle_to_us(conn: Connection, msg: Message, mission_type: int | None) -> bool:
    """Whether a mission message is addressed to us (or broadcast) and of the transfer's mission type."""
    if getattr(msg, "target_system", 0) not in (0, conn.source_system):
        return False
    if getattr(msg, "target_component", 0) not in (0, conn.source_component):
        return False
    return mission_type is None or int(getattr(msg, "mission_type", 0)) == int(mission_type)


def _check_link(conn: Connection) -> None:
    if not conn.is_open:
        raise TransferError(f"the link to the vehicle on {conn.address} went down")


def _vehicle_said(conn: Connection, mark: int) -> list[str]:
    return conn.statustexts_since(mark)


def _timeout_error(conn: Connection, what: str, timer: _Timer, started: float, mark: int) -> TransferError:
    text = f"{what} (gave up after {time.monotonic() - started:.1f} s, {timer.resends} messages resent)"
    said = _vehicle_said(conn, mark)
    if said:
        text += f"; the vehicle said: {' | '.join(said)}"
    hint = conn.link_diagnosis()
    if hint:
        text += f"; {hint}"
    return TransferError(text)


def _ack_error(conn: Connection, msg: Message, action: str, mission_type: int, mark: int) -> MissionAckError:
    deadline = time.monotonic() + _STATUSTEXT_GRACE_S
    while not _vehicle_said(conn, mark) and time.monotonic() < deadline:
        time.sleep(0.01)
    said = _vehicle_said(conn, mark)
    text = f"the vehicle refused the {type_name(mission_type)} {action}: {describe_result(msg.type)}"
    if said:
        text += f"; the vehicle said: {' | '.join(said)}"
    return MissionAckError(text, result=int(msg.type), mission_type=int(mission_type), statustexts=said)


def _with_context(exc: TransferError, prefix: str = "", suffix: str = "") -> TransferError:
    """The same error with context around its message (attributes kept)."""
    if isinstance(exc, MissionAckError):
        return MissionAckError(prefix + str(exc) + suffix, result=exc.result, mission_type=exc.mission_type,
                               statustexts=exc.statustexts)
    return TransferError(prefix + str(exc) + suffix)


def _checked_items(items: Sequence[MissionItem], mission_type: MissionType) -> tuple[MissionItem, ...]:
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


# ---------------------------------------------------------------------------------------------- upload

def _store_not_ready(conn: Connection, exc: MissionAckError) -> bool:
    """ArduPilot's answer while its mission store is not ready yet (right after boot)."""
    return (conn.autopilot == "ardupilot" and exc.result == MavMissionResult.NO_SPACE
            and any(_STORE_NOT_READY.search(text) for text in exc.statustexts))


def upload(conn: Connection, items: Sequence[MissionItem], mission_type: MissionType = MissionType.MISSION, *,
           policy: RetryPolicy = RetryPolicy(), on_progress: ProgressFn | None = None) -> TransferReport:
    """Upload one list; returns when the vehicle has ACCEPTED it, raises TransferError otherwise.

    The items' ``seq`` must be 0..N-1 in order; their mission_type is set to ``mission_type``. A
    just-booted ArduPilot's NO_SPACE is waited out for up to ``policy.startup_wait_s``.
    """
    mission_type = MissionType(mission_type)
    items = _checked_items(items, mission_type)
    deadline = time.monotonic() + policy.startup_wait_s
    while True:
        try:
            return _upload_once(conn, items, mission_type, policy, on_progress)
        except MissionAckError as exc:
            if not _store_not_ready(conn, exc):
                raise
            if time.monotonic() + _STARTUP_RETRY_S > deadline:
                raise _with_context(exc, suffix=f"; its mission store was still not ready after "
                                                f"{policy.startup_wait_s:g} s of retries (ArduPilot answers "
                                                "so right after boot): wait and upload again") from None
            log.info("upload %s: ArduPilot's mission store is not ready yet; retrying", type_name(mission_type))
            time.sleep(_STARTUP_RETRY_S)


def _upload_once(conn: Connection, items: tuple[MissionItem, ...], mission_type: MissionType, policy: RetryPolicy,
                 on_progress: ProgressFn | None) -> TransferReport:
    """One upload attempt (see :func:`upload`)."""
    count = len(items)
    started, mark = time.monotonic(), conn.statustext_count()
    ts, tc, name = conn.target_system, conn.target_component, type_name(mission_type)
    sent: set[int] = set()
    highest = -1  # highest seq the vehicle asked for so far

    def send_count() -> None:
        conn.send("mission_count", target_system=ts, target_component=tc, count=count, mission_type=mission_type)

    def send_item(seq: int) -> None:
        conn.send("mission_item_int", **item_int_fields(items[seq], ts, tc, mission_type))
        sent.add(seq)

    def handle(msg: Message) -> bool:
        """Answer one message from the vehicle; True once it has accepted the whole list."""
        nonlocal highest
        if msg.get_type() == "MISSION_ACK":
            if msg.type != MavMissionResult.ACCEPTED:
                if conn.autopilot == "ardupilot" and msg.type == MavMissionResult.INVALID_SEQUENCE and count:
                    log.info("upload %s: ArduPilot NACKed a repeated item; continuing", name)
                    return False
                raise _ack_error(conn, msg, "upload", mission_type, mark)
            if len(sent) == count:
                return True
            log.warning("upload %s: ignoring an ACCEPTED ack before all items were sent (%d of %d), "
                        "probably from an earlier transfer", name, len(sent), count)
            return False
        seq = int(msg.seq)
        if seq >= count:
            log.warning("upload %s: the vehicle asked for item %d of only %d; ignored", name, seq, count)
            return False
        if seq in sent:
            timer.resends += 1
        send_item(seq)
        if seq > highest:
            highest = seq
            timer.progress()
            if on_progress is not None:
                on_progress(mission_type, len(sent), count)
        if len(sent) == count:
            # All sent: nudge with the last item until the ACK comes (not with the item sent last,
            # which after a late duplicate request may be an earlier one).
            timer.prompt(lambda: send_item(count - 1), policy.item_timeout_s)
        else:
            timer.prompt(lambda: send_item(highest), None)
        return False

    timer = _Timer(policy)
    with conn.subscribe("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK") as sub:
        timer.prompt(send_count, None)
        send_count()
        log.debug("upload %s: MISSION_COUNT %d sent", name, count)
        while True:
            _check_link(conn)
            msg = sub.get(timer.wait_s())
            if msg is not None and _from_vehicle_to_us(conn, msg, mission_type) and handle(msg):
                break
            if not timer.tick():  # also after messages that made no progress: the bound holds
                if highest < 0:
                    what = f"the vehicle did not answer the {name} upload (MISSION_COUNT with {count} items)"
                elif len(sent) < count:
                    what = (f"the vehicle stopped asking for {name} items (it last asked for item {highest}, "
                            f"numbered from 0, of {count}): the upload is incomplete")
                else:
                    what = f"the vehicle did not confirm the {name} upload of {count} items"
                raise _timeout_error(conn, what, timer, started, mark)
    if on_progress is not None:
        on_progress(mission_type, count, count)
    elapsed = time.monotonic() - started
    log.info("uploaded %d %s items in %.2f s (%d resent)", count, name, elapsed, timer.resends)
    return TransferReport(mission_type, count, elapsed, timer.resends, tuple(_vehicle_said(conn, mark)))


# ---------------------------------------------------------------------------------------------- download

def download(conn: Connection, mission_type: MissionType = MissionType.MISSION, *,
             policy: RetryPolicy = RetryPolicy(), on_progress: ProgressFn | None = None) -> tuple[MissionItem, ...]:
    """Read one list from the vehicle, item by item, and end the transfer with MISSION_ACK(ACCEPTED)."""
    mission_type = MissionType(mission_type)
    started, mark = time.monotonic(), conn.statustext_count()
    ts, tc, name = conn.target_system, conn.target_component, type_name(mission_type)
    items: list[MissionItem] = []
    count: int | None = None

    def send_list() -> None:
        conn.send("mission_request_list", target_system=ts, target_component=tc, mission_type=mission_type)

    def send_request() -> None:
        conn.send("mission_request_int", target_system=ts, target_component=tc, seq=len(items),
                  mission_type=mission_type)

    def handle(msg: Message) -> None:
        nonlocal count
        kind = msg.get_type()
        if kind == "MISSION_ACK":
            if msg.type != MavMissionResult.ACCEPTED:
                raise _ack_error(conn, msg, "download", mission_type, mark)
        elif kind == "MISSION_COUNT":
            if count is None:  # later ones answer our repeated REQUEST_LIST
                count = int(msg.count)
                log.debug("download %s: vehicle holds %d items", name, count)
                timer.progress()
                if count:
                    timer.prompt(send_request, policy.item_timeout_s)
                    send_request()
                if on_progress is not None:
                    on_progress(mission_type, 0, count)
        elif count is not None and int(msg.seq) == len(items):  # others are late duplicates
            items.append(replace(item_from_message(msg), mission_type=int(mission_type)))
            timer.progress()
            if on_progress is not None:
                on_progress(mission_type, len(items), count)
            if len(items) < count:
                send_request()

    timer = _Timer(policy)
    with conn.subscribe("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK") as sub:
        timer.prompt(send_list, policy.item_timeout_s)
        send_list()
        while count is None or len(items) < count:
            _check_link(conn)
            msg = sub.get(timer.wait_s())
            if msg is not None and _from_vehicle_to_us(conn, msg, mission_type):
                handle(msg)
                if count is not None and len(items) == count:
                    break
            if not timer.tick():
                if count is None:
                    what = f"the vehicle did not answer the {name} download request (MISSION_REQUEST_LIST)"
                else:
                    what = f"the vehicle stopped sending {name} items at item {len(items)} of {count}"
                raise _timeout_error(conn, what, timer, started, mark)
        conn.send("mission_ack", target_system=ts, target_component=tc, type=MavMissionResult.ACCEPTED,
                  mission_type=mission_type)
    log.info("downloaded %d %s items in %.2f s (%d re-requested)", len(items), name,
             time.monotonic() - started, timer.resends)
    return tuple(items)


# ---------------------------------------------------------------------------------------------- clear, current

def clear(conn: Connection, mission_type: MissionType = MissionType.MISSION, *,
          policy: RetryPolicy = RetryPolicy()) -> TransferReport:
    """Clear one list (or all, with MissionType.ALL) with MISSION_CLEAR_ALL; waits for the ACK.

    ArduPilot refuses MissionType.ALL (MAV_MISSION_UNSUPPORTED): there the lists are cleared one by one.
    """
    mission_type = MissionType(mission_type)
    if mission_type == MissionType.ALL and not profile_for(conn.autopilot).clears_all_types:
        reports = [clear(conn, kind, policy=policy) for kind in (MissionType.MISSION, MissionType.FENCE,
                                                                   MissionType.RALLY)]
        return TransferReport(mission_type, 0, sum(r.elapsed_s for r in reports), sum(r.resends for r in reports),
                              tuple(text for r in reports for text in r.statustexts))
    started, mark = time.monotonic(), conn.statustext_count()
    ts, tc, name = conn.target_system, conn.target_component, type_name(mission_type)

    def send_clear() -> None:
        conn.send("mission_clear_all", target_system=ts, target_component=tc, mission_type=mission_type)

    timer = _Timer(policy)
    wanted = None if mission_type == MissionType.ALL else mission_type
    with conn.subscribe("MISSION_ACK") as sub:
        timer.prompt(send_clear, None)
        send_clear()
        while True:
            _check_link(conn)
            msg = sub.get(timer.wait_s())
            if msg is not None and _from_vehicle_to_us(conn, msg, wanted):
                if msg.type != MavMissionResult.ACCEPTED:
                    raise _ack_error(conn, msg, "clear", mission_type, mark)
                break
            if not timer.tick():
                raise _timeout_error(conn, f"the vehicle did not confirm clearing the {name} list",
                                     timer, started, mark)
    return TransferReport(mission_type, 0, time.monotonic() - started, timer.resends,
                          tuple(_vehicle_said(conn, mark)))


def set_current(conn: Connection, seq: int, *, policy: RetryPolicy = RetryPolicy()) -> None:
    """Make mission item ``seq`` the current one (MISSION_SET_CURRENT; confirmed by MISSION_CURRENT)."""
    if seq < 0:
        raise UsageError(f"mission item {seq} does not exist")
    started, mark = time.monotonic(), conn.statustext_count()
    ts, tc = conn.target_system, conn.target_component

    def send_set() -> None:
        conn.send("mission_set_current", target_system=ts, target_component=tc, seq=seq)

    timer = _Timer(policy)
    with conn.subscribe("MISSION_CURRENT") as sub:
        timer.prompt(send_set, None)
        send_set()
        while True:
            _check_link(conn)
            msg = sub.get(timer.wait_s())
            if msg is not None and int(msg.seq) == seq:
                return
            if not timer.tick():
                raise _timeout_error(conn, f"the vehicle did not make mission item {seq} current",
                                     timer, started, mark)


# ---------------------------------------------------------------------------------------------- whole plans

def verify_list(conn: Connection, items: Sequence[MissionItem], mission_type: MissionType, *,
                policy: RetryPolicy = RetryPolicy(), on_progress: ProgressFn | None = None) -> None:
    """Download one list and compare it with ``items``; VerificationError on any difference."""
    received = download(conn, mission_type, policy=policy, on_progress=on_progress)
    profile = profile_for(conn.autopilot)
    skip_home = mission_type == MissionType.MISSION and profile.home_item_at_seq0
    diffs = diff_items(items, received, skip_home=skip_home, profile=profile)
    if diffs:
        raise VerificationError(f"the {type_name(mission_type)} read back from the vehicle differs from the "
                                f"upload: {summarize(diffs)}")


def upload_plan(conn: Connection, plan: MissionPlan, verify: bool = True, *, policy: RetryPolicy = RetryPolicy(),
                on_progress: ProgressFn | None = None,
                on_verify_progress: ProgressFn | None = None) -> PlanUploadReport:
    """Upload the mission and the fence (and rally points if the plan has any), then read them back.

    An empty fence is uploaded too, so the vehicle is left with the plan's fence and not an old one.
    The plan must have been made for the connected autopilot (ArduPilot plans carry home at seq 0).
    ``on_verify_progress`` reports the read-back (default: ``on_progress``).
    """
    if plan.autopilot != conn.autopilot:
        raise UsageError(f"the plan was made for {plan.autopilot} but the vehicle is {conn.autopilot}; "
                         f"rebuild it for {conn.autopilot} (or pass --autopilot)")
    started = time.monotonic()
    lists = [(MissionType.MISSION, plan.mission), (MissionType.FENCE, plan.fence)]
    if plan.rally:
        lists.append((MissionType.RALLY, plan.rally))
    reports: list[TransferReport] = []
    for kind, items in lists:
        try:
            reports.append(upload(conn, items, kind, policy=policy, on_progress=on_progress))
        except TransferError as exc:
            if not reports:
                raise
            done = ", ".join(f"{r.count} {type_name(r.mission_type)} items" for r in reports)
            raise _with_context(exc, prefix=f"uploaded {done}, but then ") from None
    if verify:
        for kind, items in lists:
            verify_list(conn, _checked_items(items, kind), kind, policy=policy,
                        on_progress=on_verify_progress or on_progress)
    return PlanUploadReport(tuple(reports), verify, time.monotonic() - started)


def download_plan(conn: Connection, *, policy: RetryPolicy = RetryPolicy(), on_progress: ProgressFn | None = None,
                  home_timeout_s: float = 1.0) -> MissionPlan:
    """Read mission, fence and rally lists into a MissionPlan; home from HOME_POSITION or ArduPilot's seq 0."""
    mission = download(conn, MissionType.MISSION, policy=policy, on_progress=on_progress)
    fence = download(conn, MissionType.FENCE, policy=policy, on_progress=on_progress)
    rally = download(conn, MissionType.RALLY, policy=policy, on_progress=on_progress)
    home = conn.home_position(home_timeout_s)
    if home is None and mission and profile_for(conn.autopilot).home_item_at_seq0:
        first = mission[0]
        home = GeoPoint(first.x / 1e7, first.y / 1e7, float(first.z))
    return MissionPlan(mission=mission, fence=fence, rally=rally, home=home, autopilot=conn.autopilot,
                       metadata={"source": f"downloaded from {conn.address}"})
