"""Stamped series as recorded from topics: the value nearest a time."""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np

Value = TypeVar("Value")


def nearest_in_time(
    series: list[tuple[float, Value]], t: float, within_s: float = math.inf
) -> Value | None:
    """The value of the (stamp, value) pair whose stamp is nearest ``t`` (the first of equally
    near ones); None when ``series`` is empty or the nearest stamp is more than ``within_s``
    seconds from ``t``."""
    if not series:
        return None
    stamps = np.array([stamp for stamp, _ in series], dtype=float)
    i = int(np.argmin(np.abs(stamps - t)))
    return series[i][1] if abs(stamps[i] - t) <= within_s else None
