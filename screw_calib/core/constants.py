"""
Physical and time constants and the nanosecond stamp helpers, one copy for the whole package.

Stamps are integer nanoseconds (int64); ``builtin_interfaces/Time`` splits them into ``sec`` and
``nanosec`` by floor division, so ``nanosec`` is always in ``[0, NS_PER_S)``.
"""

from __future__ import annotations

from typing import Any

#: Nanoseconds per second.
NS_PER_S = 1_000_000_000
#: Seconds per nanosecond (the factor of every stamp-difference-to-seconds conversion).
S_PER_NS = 1e-9
#: Standard acceleration of gravity [m/s^2].
STANDARD_GRAVITY = 9.80665
#: How identification treats gravity: detect it from the rests, assume it, or assume none.
GRAVITY_MODES = ('auto', 'on', 'off')


def stamp_ns(sec: int, nanosec: int) -> int:
    """Integer nanosecond stamp ``sec * NS_PER_S + nanosec`` of a seconds/nanoseconds pair."""
    return int(sec) * NS_PER_S + int(nanosec)


def stamp_ns_from_time(stamp: Any) -> int:
    """Nanosecond stamp of a ``builtin_interfaces/Time`` (any object with ``sec``, ``nanosec``)."""
    return stamp_ns(stamp.sec, stamp.nanosec)


def split_stamp_ns(stamp: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of a nanosecond stamp, floor division (``0 <= nanosec < NS_PER_S``)."""
    return divmod(int(stamp), NS_PER_S)
