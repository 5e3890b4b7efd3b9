"""The project's exception hierarchy; each error carries the CLI exit code it maps to."""

from __future__ import annotations


class UavgsoError(Exception):
    """Base of every error uavgso reports to a user as one line."""

    exit_code = 1


class UsageError(UavgsoError, ValueError):
    """Bad command-line usage or a malformed argument (exit 2)."""

    exit_code = 2


class MissionFileError(UsageError):
    """A mission file that cannot be read or does not validate (exit 2)."""


class PlanningError(UavgsoError):
    """No collision-free path could be planned (exit 6)."""

    exit_code = 6


class LinkError(UavgsoError, OSError):
    """A MAVLink link failed (exit 4 unless a subclass says otherwise)."""

    exit_code = 4


class ConnectionTimeout(LinkError):
    """No heartbeat from the autopilot within the timeout (exit 3)."""

    exit_code = 3


class TransferError(LinkError):
    """A mission transfer was refused by the vehicle or timed out (exit 4)."""

    exit_code = 4


class VerificationError(LinkError):
    """The mission read back from the vehicle differs from what was uploaded (exit 5)."""

    exit_code = 5


class FlightError(LinkError):
    """An offboard flight or AUTO mission was aborted (exit 7)."""

    exit_code = 7


class Terminated(KeyboardInterrupt):
    """SIGTERM (systemd, ``docker stop``): handled exactly like Ctrl-C (a flight commands hold first), exit 143."""


def interrupted_exit_code(exc: BaseException) -> int:
    """143 after SIGTERM, 130 after Ctrl-C (the shell's 128 + signal number)."""
    return 143 if isinstance(exc, Terminated) else 130
