"""The GCS side of the MAVLink mission protocol: upload, download, clear, set current; for the mission,
fence and rally lists alike (they differ only in ``mission_type``). And :func:`upload_plan`, which puts
a whole MissionPlan on the vehicle as one operation and reads it back to verify it.

One list's upload and download, with their timing, restarts and the read-back that settles a lost final
ACK, are in :mod:`uavgso.link.list_transfer` (its docstring explains the timing). Clear and set-current
resend their command once per ``request_timeout_s`` and fail after ``max_retries`` silent rounds.

:func:`upload_plan` uploads the mission, then the fence (an empty one too, so that an old fence does
not stay behind), then the rally points if the plan has any, and verifies them by reading them back.
If any step fails, the error says what the vehicle now holds, list by list (``vehicle_holds`` on the
exception and the end of its message): the new list, its old one, one that may be partly overwritten
(ArduPilot writes mission and rally items as they arrive; PX4 and MAVSDK replace a list only once it is
complete), one that may be either, or one that read back different from the plan. So a vehicle is
never left with a mix of new and old lists without the user being told.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..autopilot.profiles import profile_for
from ..errors import TransferError, UsageError, VerificationError
from ..mission.items import GeoPoint, MavMissionResult, MissionItem, MissionPlan, MissionType
from .connection import Connection
from .list_transfer import (MissionAckError, ProgressFn, RetryPolicy, TransferReport, ack_error, check_link,
                            checked_items, download_list, from_vehicle_to_us, read_back_diffs, timeout_error,
                            upload_list, with_context)
from .messages import type_name
from .verify import summarize

__all__ = ["MissionAckError", "PlanUploadReport", "ProgressFn", "RetryPolicy", "TransferReport", "clear",
           "download", "download_plan", "set_current", "upload", "upload_plan", "verify_list"]

log = logging.getLogger(__name__)

#: What :func:`upload_plan` left on the vehicle, per list (the ``vehicle_holds`` of its errors).
NEW, VERIFIED, OLD, MIXED, UNKNOWN, DIFFERS = "new", "verified", "old", "mixed", "unknown", "differs"
_HOLDS_WORDS = {
    NEW: "the new {name} (acknowledged)", VERIFIED: "the new {name}", OLD: "its old {name}",
    MIXED: "a {name} that may be partly overwritten", UNKNOWN: "a {name} that may be the new or the old one",
    DIFFERS: "a {name} that differs from the plan",
}


@dataclass(frozen=True, slots=True)
class PlanUploadReport:
    """Result of :func:`upload_plan`: one report per uploaded list, and whether it was read back equal."""

    uploads: tuple[TransferReport, ...]
    verified: bool
    elapsed_s: float

    def count(self, mission_type: MissionType) -> int:
        return sum(r.count for r in self.uploads if r.mission_type == mission_type)


# ---------------------------------------------------------------------------------------------- one list

def upload(conn: Connection, items: Sequence[MissionItem], mission_type: MissionType = MissionType.MISSION, *,
           policy: RetryPolicy = RetryPolicy(), on_progress: ProgressFn | None = None) -> TransferReport:
    """Upload one list; returns when the vehicle has ACCEPTED it (or, its ACK lost, read it back equal),
    raises TransferError otherwise.

    The items' ``seq`` must be 0..N-1 in order; their mission_type is set to ``mission_type``. A
    just-booted ArduPilot's NO_SPACE and a busy vehicle are waited out for up to ``policy.startup_wait_s``.
    """
    return upload_list(conn, items, MissionType(mission_type), policy=policy, on_progress=on_progress)


def download(conn: Connection, mission_type: MissionType = MissionType.MISSION, *,
             policy: RetryPolicy = RetryPolicy(), on_progress: ProgressFn | None = None) -> tuple[MissionItem, ...]:
    """Read one list from the vehicle, item by item, and end the transfer with MISSION_ACK(ACCEPTED)."""
    return download_list(conn, MissionType(mission_type), policy=policy, on_progress=on_progress)


def verify_list(conn: Connection, items: Sequence[MissionItem], mission_type: MissionType, *,
                policy: RetryPolicy = RetryPolicy(), on_progress: ProgressFn | None = None) -> None:
    """Download one list and compare it with ``items``; VerificationError on any difference."""
    diffs = read_back_diffs(conn, items, MissionType(mission_type), policy=policy, on_progress=on_progress)
    if diffs:
        raise VerificationError(f"the {type_name(mission_type)} read back from the vehicle differs from the "
                                f"upload: {summarize(diffs)}")


# ---------------------------------------------------------------------------------------------- clear, current

class _Timer:
    """A command resent once per ``request_timeout_s`` until answered, for ``max_retries`` rounds."""

    def __init__(self, policy: RetryPolicy, resend: Callable[[], None]) -> None:
        self.policy, self._resend = policy, resend
        self.started = time.monotonic()
        self.retries = self.resends = 0
        self._window_end = self.started + policy.request_timeout_s

    def wait_s(self) -> float:
        return max(0.0, self._window_end - time.monotonic())

    def tick(self) -> bool:
        """Resend if the window ran out; False once the retries are used up."""
        now = time.monotonic()
        if now < self._window_end:
            return True
        self.retries += 1
        if self.retries > self.policy.max_retries:
            return False
        self._window_end = now + self.policy.request_timeout_s
        self.resends += 1
        self._resend()
        return True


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
    mark = conn.statustext_count()
    ts, tc, name = conn.target_system, conn.target_component, type_name(mission_type)

    def send_clear() -> None:
        conn.send("mission_clear_all", target_system=ts, target_component=tc, mission_type=mission_type)

    timer = _Timer(policy, send_clear)
    wanted = None if mission_type == MissionType.ALL else mission_type
    with conn.subscribe("MISSION_ACK") as sub:
        send_clear()
        while True:
            check_link(conn)
            msg = sub.get(timer.wait_s())
            if msg is not None and from_vehicle_to_us(conn, msg, wanted):
                if msg.type != MavMissionResult.ACCEPTED:
                    raise ack_error(conn, msg, "clear", mission_type, mark)
                break
            if not timer.tick():
                raise timeout_error(conn, f"the vehicle did not confirm clearing the {name} list", timer.started,
                                    timer.resends, mark)
    return TransferReport(mission_type, 0, time.monotonic() - timer.started, timer.resends,
                          tuple(conn.statustexts_since(mark)))


def set_current(conn: Connection, seq: int, *, policy: RetryPolicy = RetryPolicy()) -> None:
    """Make mission item ``seq`` the current one (MISSION_SET_CURRENT; confirmed by MISSION_CURRENT)."""
    if seq < 0:
        raise UsageError(f"mission item {seq} does not exist")
    mark = conn.statustext_count()

    def send_set() -> None:
        conn.send("mission_set_current", target_system=conn.target_system, target_component=conn.target_component,
                  seq=seq)

    timer = _Timer(policy, send_set)
    with conn.subscribe("MISSION_CURRENT") as sub:
        send_set()
        while True:
            check_link(conn)
            msg = sub.get(timer.wait_s())
            if msg is not None and int(msg.seq) == seq:
                return
            if not timer.tick():
                raise timeout_error(conn, f"the vehicle did not make mission item {seq} current", timer.started,
                                    timer.resends, mark)


# ---------------------------------------------------------------------------------------------- whole plans

def _plan_lists(plan: MissionPlan) -> list[tuple[MissionType, tuple[MissionItem, ...]]]:
    lists = [(MissionType.MISSION, plan.mission), (MissionType.FENCE, plan.fence)]
    if plan.rally:
        lists.append((MissionType.RALLY, plan.rally))
    return [(kind, checked_items(items, kind)) for kind, items in lists]


def _state_after_failure(conn: Connection, kind: MissionType, count: int, items_sent: int) -> str:
    """What a list whose upload failed holds, from how far the upload got."""
    if items_sent == 0:
        return OLD
    if items_sent >= count:
        return UNKNOWN  # all sent, not confirmed, and not readable either
    writes_as_it_goes = conn.autopilot == "ardupilot" and kind != MissionType.FENCE
    return MIXED if writes_as_it_goes else OLD


def _describe_holdings(holds: dict[MissionType, str]) -> str:
    """``the vehicle now holds the new mission and its old fence: ...`` for an upload_plan error."""
    names = {MissionType.MISSION: "mission", MissionType.FENCE: "fence", MissionType.RALLY: "rally points"}
    parts = [_HOLDS_WORDS[state].format(name=names[kind]) for kind, state in holds.items()]
    text = ", ".join(parts[:-1]) + (" and " if len(parts) > 1 else "") + parts[-1]
    if all(state == OLD for state in holds.values()):
        return f"the vehicle still holds {text}"
    return f"the vehicle now holds {text}: upload again (or clear) before flying"


def _plan_error(exc: TransferError, prefix: str, holds: dict[MissionType, str]) -> TransferError:
    new = with_context(exc, prefix=prefix, suffix=f"; {_describe_holdings(holds)}")
    new.vehicle_holds = dict(holds)  # type: ignore[attr-defined]
    return new


def upload_plan(conn: Connection, plan: MissionPlan, verify: bool = True, *, policy: RetryPolicy = RetryPolicy(),
                on_progress: ProgressFn | None = None,
                on_verify_progress: ProgressFn | None = None) -> PlanUploadReport:
    """Upload the mission and the fence (and rally points if the plan has any), then read them back.

    One operation: it either returns with every list on the vehicle (and read back equal, with
    ``verify``), or raises an error whose message and ``vehicle_holds`` say what the vehicle holds now.
    The plan must have been made for the connected autopilot (ArduPilot plans carry home at seq 0).
    ``on_verify_progress`` reports the read-back (default: ``on_progress``).
    """
    if plan.autopilot != conn.autopilot:
        raise UsageError(f"the plan was made for {plan.autopilot} but the vehicle is {conn.autopilot}; "
                         f"rebuild it for {conn.autopilot} (or pass --autopilot)")
    started = time.monotonic()
    lists = _plan_lists(plan)
    holds = {kind: OLD for kind, _ in lists}
    reports: list[TransferReport] = []
    for kind, items in lists:
        try:
            report = upload(conn, items, kind, policy=policy, on_progress=on_progress)
        except TransferError as exc:
            holds[kind] = _state_after_failure(conn, kind, len(items), getattr(exc, "items_sent", 0))
            done = ", ".join(f"{r.count} {type_name(r.mission_type)} items" for r in reports)
            raise _plan_error(exc, f"uploaded {done}, but then " if reports else "", holds) from None
        reports.append(report)
        holds[kind] = VERIFIED if report.read_back else NEW
    if verify:
        for (kind, items), report in zip(lists, reports):
            if report.read_back:
                continue  # its lost ACK was settled by reading it back: already compared
            try:
                verify_list(conn, items, kind, policy=policy, on_progress=on_verify_progress or on_progress)
            except VerificationError as exc:
                holds[kind] = DIFFERS
                raise _plan_error(exc, "", holds) from None
            except TransferError as exc:
                raise _plan_error(exc, f"uploaded the plan, but reading the {type_name(kind)} back failed: ",
                                  holds) from None
            holds[kind] = VERIFIED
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
