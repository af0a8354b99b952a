"""Pure-Python twins of the core's controllers (:mod:`selfsense.control.controllers`).

Same equations, same order of floating-point operations as
``crates/selfsense-core/src/control/``, so results agree to the last bit; plain
:mod:`math`, no numpy. SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SATURATED, SLEW_LIMITED, INTEGRAL_CLAMPED, NAN_HOLD, MANUAL = 1, 2, 4, 8, 16


def _clamp(x: float, lo: float, hi: float) -> float:
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@dataclass
class PidOutput:
    """One step's command ``u`` and its parts ``p``, ``i``, ``d``, ``ff``; status ``flags``."""

    u: float = 0.0
    p: float = 0.0
    i: float = 0.0
    d: float = 0.0
    ff: float = 0.0
    flags: int = 0


class ReferencePid:
    """Reference PID: see :class:`selfsense.Pid` for the parameters and equations.

    Parameters
    ----------
    kp, ki, kd : float
        Gains (ki in 1/s, kd in s).
    dt : float
        Nominal step, s.
    tf, b, c, out_min, out_max, int_min, int_max, slew : float
        As for :class:`selfsense.Pid`.
    anti_windup : {"conditional", "back_calculation", "none"}
        Anti-windup scheme.
    tt : float, optional
        Back-calculation tracking time, s (default ``dt``).
    """

    def __init__(
        self,
        kp,
        ki,
        kd,
        dt,
        *,
        tf=0.0,
        b=1.0,
        c=0.0,
        out_min=-math.inf,
        out_max=math.inf,
        int_min=-math.inf,
        int_max=math.inf,
        slew=math.inf,
        anti_windup="conditional",
        tt=None,
    ):
        self.kp, self.ki, self.kd, self.dt, self.tf = kp, ki, kd, dt, tf
        self.b, self.c = b, c
        self.out_min, self.out_max, self.int_min, self.int_max = out_min, out_max, int_min, int_max
        self.slew, self.anti_windup = slew, anti_windup
        self.tt = dt if tt is None else tt
        self.manual = None
        self.reset()

    def reset(self) -> None:
        """Forget the state."""
        self.integral = 0.0
        self.deriv = 0.0
        self.prev_ed = 0.0
        self.primed = False
        self.last = PidOutput()
        self.has_output = False

    def set_manual(self, u: float) -> None:
        """Manual mode with output ``u``."""
        self.manual = u

    def set_auto(self) -> None:
        """Automatic mode."""
        self.manual = None

    def step(self, r: float, y: float, ff: float = 0.0, dt: float | None = None) -> PidOutput:
        """One step; returns the command and its parts."""
        dt = self.dt if dt is None else dt
        mode = MANUAL if self.manual is not None else 0
        if not all(math.isfinite(v) for v in (r, y, ff, dt)) or not dt > 0.0:
            self.last = PidOutput(
                self.last.u, self.last.p, self.last.i, self.last.d, self.last.ff, NAN_HOLD | mode
            )
            return self.last
        fl = mode
        ed = self.c * r - y
        prev_ed = self.prev_ed if self.primed else ed
        den = self.tf + dt
        d = (self.tf / den) * self.deriv + (self.kd / den) * (ed - prev_ed)
        p = self.kp * (self.b * r - y)
        e = r - y
        if self.manual is not None:
            u = _clamp(self.manual, self.out_min, self.out_max)
            if u != self.manual:
                fl |= SATURATED
            i = _clamp(u - p - d - ff, self.int_min, self.int_max)
        else:
            rest = (p + d) + ff
            step = (self.ki * dt) * e
            i = self.integral + step
            if self.anti_windup == "conditional":
                v = rest + i
                if (v > self.out_max and step > 0.0) or (v < self.out_min and step < 0.0):
                    i = self.integral
            ic = _clamp(i, self.int_min, self.int_max)
            if ic != i:
                fl |= INTEGRAL_CLAMPED
            i = ic
            v = rest + i
            u = _clamp(v, self.out_min, self.out_max)
            if u != v:
                fl |= SATURATED
            if self.has_output and math.isfinite(self.slew):
                du = self.slew * dt
                us = _clamp(u, self.last.u - du, self.last.u + du)
                if us != u:
                    fl |= SLEW_LIMITED
                    u = us
            if self.anti_windup == "back_calculation":
                i = _clamp(i + (dt / self.tt) * (u - v), self.int_min, self.int_max)
        if not all(math.isfinite(v) for v in (u, i, d, ed)):  # overflowed: hold
            self.last = PidOutput(
                self.last.u, self.last.p, self.last.i, self.last.d, self.last.ff, NAN_HOLD | mode
            )
            return self.last
        self.integral, self.deriv, self.prev_ed = i, d, ed
        self.primed = self.has_output = True
        self.last = PidOutput(u, p, i, d, ff, fl)
        return self.last


class ReferenceLowPass1:
    """Reference first-order low-pass: see :class:`selfsense.LowPass1`.

    Parameters
    ----------
    cutoff : float
        Corner frequency, Hz.
    dt : float
        Step, s.
    """

    def __init__(self, cutoff: float, dt: float):
        self.cutoff, self.dt = cutoff, dt
        self.alpha = -math.expm1(-2.0 * math.pi * cutoff * dt)
        self.y, self.primed = 0.0, False

    def step(self, x: float) -> float:
        """One sample."""
        if not math.isfinite(x):
            return self.y
        if not self.primed:
            self.y, self.primed = x, True
        else:
            y = self.y + self.alpha * (x - self.y)
            # x - y overflows near +-MAX: the convex form cannot
            self.y = y if math.isfinite(y) else self.alpha * x + (1.0 - self.alpha) * self.y
        return self.y


class ReferenceBiquad:
    """Reference biquad (transposed direct form II) from ``b = (b0, b1, b2)``, ``a = (a1, a2)``.

    Parameters
    ----------
    b : sequence of float
        Numerator coefficients.
    a : sequence of float
        Denominator coefficients after ``a0 = 1``.
    """

    def __init__(self, b, a):
        self.b, self.a = list(b), list(a)
        self.s = [0.0, 0.0]
        self.y = 0.0

    def step(self, x: float) -> float:
        """One sample (a non-finite input or result returns the last output, state kept)."""
        b, a, s = self.b, self.a, self.s
        y = b[0] * x + s[0]
        s0 = b[1] * x - a[0] * y + s[1]
        s1 = b[2] * x - a[1] * y
        if not all(math.isfinite(v) for v in (y, s0, s1)):
            return self.y
        s[0], s[1], self.y = s0, s1, y
        return y
