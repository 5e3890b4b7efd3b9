"""Argument types for numeric options: the value is checked where argparse reads it, so ``--seed -5`` or
``--timeout-s inf`` is a one-line usage error (exit 2) before any work, never a traceback or a wait."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def int_at_least(low: int, high: int | None = None) -> Callable[[str], int]:
    """A whole number >= ``low`` (and <= ``high``)."""
    def parse(text: str) -> int:
        value = _integer(text)
        if value < low or (high is not None and value > high):
            bound = f"between {low} and {high}" if high is not None else f">= {low}"
            raise argparse.ArgumentTypeError(f"must be {bound}, got {value}")
        return value
    parse.__name__ = "int"  # argparse names the type in its messages
    return parse


def float_in(low: float, high: float | None = None, *, low_open: bool = False) -> Callable[[str], float]:
    """A finite number >= ``low`` (> ``low`` when ``low_open``) and <= ``high``."""
    def parse(text: str) -> float:
        value = _number(text)
        if (value <= low if low_open else value < low) or (high is not None and value > high):
            bound = f"{'>' if low_open else '>='} {low:g}" + (f" and <= {high:g}" if high is not None else "")
            raise argparse.ArgumentTypeError(f"must be a number {bound}, got {text}")
        return value
    parse.__name__ = "float"
    return parse


seed = int_at_least(0)
count = int_at_least(1)
non_negative_int = int_at_least(0)
positive = float_in(0.0, low_open=True)
non_negative = float_in(0.0)
fraction = float_in(0.0, 1.0)
system_id = int_at_least(1, 255)
