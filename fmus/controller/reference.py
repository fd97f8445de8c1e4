"""Reference generator of the controller: desired position along the surface and normal force.

Both references are piecewise profiles through (time, value) waypoints:
- position: smooth segments between waypoints, each a quintic blend (zero velocity and
  acceleration at both ends, so the PID's derivative term sees no steps) or a cosine blend;
- force: a piecewise-linear profile (ramps and holds; a step is two waypoints at one time).

The default profiles are the paper's rigid 30 s experiment (Figs. 7-8, 11), built from
``Task.default()``: the tip runs from the work point's x over ``Task.stroke`` and back in
``duration``, and the desired force stays 0 N for the first ``force_start_fraction`` of the
run (Fig. 11: no deflection at zero force), then climbs in ``force_levels`` equal ramps and
holds to ``Task.force_max``. A waypoint list can also be given as text, ``"t:v, t:v, ..."``,
which is how the FMU's string parameters carry custom profiles.
"""
from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from typing import Tuple

import ctypes
import math

import numpy as np

__all__ = ["Profile", "parse_waypoints", "default_position_profile", "default_force_profile"]

BLENDS = ("quintic", "cosine", "linear")


@dataclass(frozen=True)
class Profile:
    """A scalar reference through waypoints ``(times[i], values[i])``, held outside them.

    times must be non-decreasing (equal times make a step); blend is "quintic", "cosine" or
    "linear" (the shape of each segment).
    """

    times: Tuple[float, ...]
    values: Tuple[float, ...]
    blend: str = "quintic"

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        v = np.asarray(self.values, dtype=float)
        if t.ndim != 1 or t.size == 0 or t.shape != v.shape:
            raise ValueError(f"profile needs equally many times and values (at least one), "
                             f"got {t.size} times and {v.size} values")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValueError(f"profile waypoints must be finite, got times {self.times} "
                             f"and values {self.values}")
        if np.any(np.diff(t) < 0.0):
            raise ValueError(f"profile times must be non-decreasing, got {self.times}")
        if self.blend not in BLENDS:
            raise ValueError(f"profile blend {self.blend!r} is not one of {BLENDS}")
        # plain float tuples: evaluated every sample
        object.__setattr__(self, "times", tuple(float(x) for x in t))
        object.__setattr__(self, "values", tuple(float(x) for x in v))

    def __call__(self, t: float) -> Tuple[float, float]:
        """(value, d value / dt) at time t [s]."""
        times, values = self.times, self.values
        if t <= times[0]:
            return float(values[0]), 0.0
        if t >= times[-1]:
            return float(values[-1]), 0.0
        i = bisect_right(times, t) - 1  # times[i] <= t < times[i+1]
        t0, t1 = times[i], times[i + 1]
        v0, v1 = values[i], values[i + 1]
        T = t1 - t0
        s = (t - t0) / T
        if self.blend == "quintic":
            f = s**3 * (10.0 - 15.0 * s + 6.0 * s * s)
            df = 30.0 * s * s * (1.0 - s) ** 2
        elif self.blend == "cosine":
            f = 0.5 - 0.5 * math.cos(math.pi * s)
            df = 0.5 * math.pi * math.sin(math.pi * s)
        else:
            f, df = s, 1.0
        return v0 + (v1 - v0) * f, (v1 - v0) * df / T


def parse_waypoints(text: str, what: str) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
    """Parse ``"t0:v0, t1:v1, ..."`` into (times, values); ValueError names ``what``."""
    times, values = [], []
    for item in text.replace(";", ",").split(","):
        item = item.strip()
        if not item:
            continue
        try:
            t_s, v_s = item.split(":")
            times.append(float(t_s))
            values.append(float(v_s))
        except ValueError:
            raise ValueError(f"{what}: waypoint {item!r} is not 'time:value' "
                             f"(expected e.g. '0:0.28, 15:0.32, 30:0.28')") from None
    if not times:
        raise ValueError(f"{what}: no waypoints in {text!r} (expected e.g. '0:0, 5:0.3')")
    return tuple(times), tuple(values)


def default_position_profile(x_start: float, stroke: float, duration: float,
                             blend: str = "quintic") -> Profile:
    """x from ``x_start`` over ``stroke`` and back, one smooth segment each way."""
    if not duration > 0.0:
        raise ValueError(f"duration = {duration!r} s must be > 0")
    return Profile((0.0, 0.5 * duration, duration), (x_start, x_start + stroke, x_start), blend)


def default_force_profile(force_max: float, duration: float, start_fraction: float = 0.15,
                          levels: int = 3, ramp_time: float = 1.0,
                          end_fraction: float = 0.75, blend: str = "cosine",
                          c_code: bool = True) -> Profile:
    """0 N until ``start_fraction * duration``, then ``levels`` ramps of ``ramp_time`` to
    equal force levels, spread until ``end_fraction * duration``, the last at ``force_max``,
    held to the end.

    The waypoints are computed in C (csrc/hybrid_law.c's hc_force_profile, the native
    build's too, through fmus.common.clib); this Python loop is the fallback where no
    library loads (FLEXPM_NATIVE=0, no compiler) and with ``c_code=False``: the same
    operations, the same doubles."""
    if not duration > 0.0:
        raise ValueError(f"duration = {duration!r} s must be > 0")
    if not 0.0 <= start_fraction < end_fraction <= 1.0:
        raise ValueError(f"force profile fractions must satisfy 0 <= start_fraction "
                         f"({start_fraction}) < end_fraction ({end_fraction}) <= 1")
    if levels < 1:
        raise ValueError(f"force profile levels = {levels} must be >= 1")
    c = _c_force_profile() if c_code and levels <= _C_LEVELS_MAX else None
    if c is not None:
        n = 2 * levels + 1
        t, v = (ctypes.c_double * n)(), (ctypes.c_double * n)()
        got = c(float(force_max), float(duration), float(start_fraction), int(levels),
                float(ramp_time), float(end_fraction), t, v, n)
        if got == -2:
            raise ValueError(f"force profile ramp_time = {ramp_time} s must be > 0")
        if got == n:
            return Profile(tuple(t), tuple(v), blend)
    t0 = start_fraction * duration
    span = (end_fraction - start_fraction) * duration
    dt = span / levels
    ramp = min(ramp_time, dt)
    if ramp <= 0.0:
        raise ValueError(f"force profile ramp_time = {ramp_time} s must be > 0")
    times: list = [0.0, t0]
    values: list = [0.0, 0.0]
    for k in range(levels):
        level = force_max * (k + 1) / levels
        ts = t0 + k * dt
        times += [ts + ramp, ts + dt] if k < levels - 1 else [ts + ramp]
        values += [level, level] if k < levels - 1 else [level]
    return Profile(tuple(times), tuple(values), blend)


#: the C library's source (the controller's sample and its force profile)
_C_SOURCE = "controller/csrc/hybrid_law.c"
# the C function takes an int count of levels
_C_LEVELS_MAX = 2 ** 30
_c_profile = []  # [function or None], once per process


def _c_force_profile():
    """hc_force_profile from the controller's C library, or None (no library, disabled)."""
    if not _c_profile:
        from ..common import clib
        lib = clib.load(_C_SOURCE)
        fn = None
        if lib is not None:
            try:
                fn = lib.hc_force_profile
                fn.restype = ctypes.c_int
                fn.argtypes = [ctypes.c_double] * 3 + [ctypes.c_int] + [ctypes.c_double] * 2 + [
                    ctypes.POINTER(ctypes.c_double)] * 2 + [ctypes.c_int]
            except AttributeError:  # a library of an older source: never guess
                fn = None
        _c_profile.append(fn)
    return _c_profile[0]
