"""Pure-Python twins of ``selfsense-core``'s ``solve`` module (forward model and solvers).

Plain loops over :mod:`math` and :mod:`cmath`, no numpy: slow, written to be read
against ``docs/a1-derivation.md`` and the paper's Appendix A1 (eqs. A1-1 ... A1-19).
Every function takes plain floats (SI units: ohms, farads, hertz, volts) and sequences
of complex phasors; the tests check :func:`selfsense.solve_capacitance` and
:func:`selfsense.forward` against these, element by element, status codes included.

Status codes (the same integers as :class:`selfsense.SolveStatus`):

====  ====================  ==========================================================
0     OK
1     NOT_FINITE            ``vnet`` or ``vm`` holds NaN or an infinity
2     NO_SIGNAL             ``vnet == 0``
3     VM_NOT_BELOW_VNET     ``|vm| >= |vnet|`` (impossible for a passive network)
4     ZERO_CURRENT          ``vm == 0`` or the transducer current ``Ia`` is zero
5     NOT_CAPACITIVE        the recovered transducer is not a positive capacitance
6     ASIN_DOMAIN           an ``asin`` argument of the A1 chain is outside [-1, 1]
7     SQRT_DOMAIN           a square-root argument of the A1 chain is negative
====  ====================  ==========================================================
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Iterable
from typing import NamedTuple

__all__ = [
    "OK",
    "NOT_FINITE",
    "NO_SIGNAL",
    "VM_NOT_BELOW_VNET",
    "ZERO_CURRENT",
    "NOT_CAPACITIVE",
    "ASIN_DOMAIN",
    "SQRT_DOMAIN",
    "supply_impedance",
    "supply_impedance_a1",
    "forward",
    "solve_phasor",
    "solve_a1_printed",
    "solve_a1",
    "solve_a1_exact",
    "solve",
    "Solution",
    "Phasors",
]

(
    OK,
    NOT_FINITE,
    NO_SIGNAL,
    VM_NOT_BELOW_VNET,
    ZERO_CURRENT,
    NOT_CAPACITIVE,
    ASIN_DOMAIN,
    SQRT_DOMAIN,
) = range(8)

NAN = float("nan")
INF = float("inf")


class Solution(NamedTuple):
    """One solved element: Ca (F), Rs (ohm), Rp (ohm), tan delta (1), status code."""

    ca: float
    rs: float
    rp: float
    tan_delta: float
    status: int


class Phasors(NamedTuple):
    """Steady-state phasors of the network for one Ca (V and A, complex)."""

    vm: complex
    vj: complex
    im: complex
    it: complex
    ia: complex
    va: complex
    vo: complex


ASIN_ROUNDING = 1e-12  # |argument| - 1 up to this is rounding, not a domain error


def _asin(s: float) -> float | None:
    """asin, with arguments beyond +-1 by rounding only clamped; None outside the domain."""
    if abs(s) <= 1.0:
        return math.asin(s)
    if abs(s) <= 1.0 + ASIN_ROUNDING:
        return math.copysign(math.pi / 2.0, s)
    return None


def _bad(status: int) -> Solution:
    return Solution(NAN, NAN, NAN, NAN, status)


def supply_impedance(rps: float, rpp: float, cf: float, f: float) -> complex:
    """Exact small-signal supply impedance ``Rpp || (Rps + 1/(j w Cf))``, ohm.

    ``rpp = inf`` (no bleeder) gives ``Rps + 1/(j w Cf)``.
    """
    w = 2.0 * math.pi * f
    zs = complex(rps, -1.0 / (w * cf))
    return zs / (1.0 + zs / rpp)


def supply_impedance_a1(rps: float, rpp: float, cf: float, f: float) -> complex:
    """The supply impedance implied by eqs. A1-10 ... A1-14 (magnitudes combined), ohm.

    A1-10 gives the magnitude ``Rpp*|Zs| / (Rpp + |Zs|)`` and A1-11 ... A1-14 the angle
    ``rho`` by which ``Ia`` leads ``Vo``; the implied impedance is ``|Z| exp(-j rho)``.
    """
    w = 2.0 * math.pi * f
    zc = 1.0 / (w * cf)
    zs = math.hypot(rps, zc)
    mag = zs / (1.0 + zs / rpp)  # A1-10: Rpp*|Zs|/(Rpp + |Zs|), written to allow Rpp = inf
    gamma = math.atan(rps / zc)  # A1-11
    om = math.pi / 2.0 - gamma  # A1-12
    a = _asin((mag / rpp) * math.sin(math.pi - om))  # A1-13 / A1-14: (Ipp/Ia) sin(pi - omega)
    if a is None:
        return complex(NAN, NAN)
    rho = om - a  # A1-14
    return cmath.rect(mag, -rho)


def forward(
    ca: Iterable[float],
    rm: float,
    ct: float,
    rs: float,
    rp: float,
    rps: float,
    rpp: float,
    cf: float,
    f: float,
    vnet: complex,
) -> list[Phasors]:
    """Exact steady-state phasors of the network (design notes section 1) for each Ca.

    ``rp = inf`` is a lossless dielectric; ``rpp = inf`` a supply without bleeder.
    """
    w = 2.0 * math.pi * f
    zsup = supply_impedance(rps, rpp, cf, f)
    g = 1.0 / rp
    out = []
    for c in ca:
        za = rs + 1.0 / complex(g, w * c)  # Rs + (Ca || Rp)
        zb = za + zsup  # the whole branch from the junction to ground
        yj = complex(0.0, w * ct) + 1.0 / zb  # admittance from the junction to ground
        d = 1.0 + rm * yj
        vj = vnet / d
        vm = vnet * (rm * yj) / d
        ia = vj / zb
        out.append(Phasors(vm, vj, vm / rm, complex(0.0, w * ct) * vj, ia, ia * za, ia * zsup))
    return out


def _screen(vnet: complex, vm: complex) -> int:
    if not (cmath.isfinite(vnet) and cmath.isfinite(vm)):
        return NOT_FINITE
    if vnet == 0:
        return NO_SIGNAL
    s = max(abs(vnet.real), abs(vnet.imag))  # scale first: |vnet| may overflow a float
    if math.hypot(vm.real / s, vm.imag / s) >= math.hypot(vnet.real / s, vnet.imag / s):
        return VM_NOT_BELOW_VNET
    if vm == 0:
        return ZERO_CURRENT
    return OK


def solve_phasor(
    vnet: complex,
    vm: complex,
    rm: float,
    ct: float,
    rs: float | None,
    rps: float,
    rpp: float,
    cf: float,
    f: float,
) -> Solution:
    """Complex inversion (design notes section 2).

    ``rs=None``: lossless dielectric, returns Ca and Rs = Re Zt. ``rs`` given: returns Ca,
    Rp and tan delta from ``1/(Zt - Rs) = j w Ca + 1/Rp``.
    """
    st = _screen(vnet, vm)
    if st != OK:
        return _bad(st)
    w = 2.0 * math.pi * f
    im = vm / rm
    vj = vnet - vm
    it = complex(0.0, w * ct) * vj
    ia = im - it
    if ia == 0:
        return _bad(ZERO_CURRENT)
    va = vj - ia * supply_impedance(rps, rpp, cf, f)
    zt = va / ia
    if rs is None:
        x = -zt.imag
        ca = 1.0 / (w * x) if x != 0.0 else INF
        if not (ca > 0.0 and math.isfinite(ca)):
            return _bad(NOT_CAPACITIVE)
        return Solution(ca, zt.real, INF, 0.0, OK)
    zd = zt - rs
    if zd == 0:
        return _bad(NOT_CAPACITIVE)
    y = 1.0 / zd
    ca = y.imag / w
    if not (ca > 0.0 and math.isfinite(ca)):
        return _bad(NOT_CAPACITIVE)
    rp = INF if y.real == 0.0 else 1.0 / y.real
    return Solution(ca, rs, rp, y.real / y.imag, OK)


def _polar(vnet: complex, vm: complex) -> tuple[float, float, float]:
    """|Vnet|, |Vm| and theta, the phase by which Vm leads Vnet (rad)."""
    return abs(vnet), abs(vm), cmath.phase(vm / vnet)


def _a1_chain(
    vnet: complex,
    vm: complex,
    rm: float,
    ct: float,
    rs: float,
    rps: float,
    rpp: float,
    cf: float,
    f: float,
    printed: bool,
) -> Solution:
    # The gate every method shares: the chain works on magnitudes and one angle and
    # would return a plausible Ca for a dead Vm channel, so the measurement must first
    # pass the exact inversion's test that a capacitive transducer produces it.
    gate = solve_phasor(vnet, vm, rm, ct, None, rps, rpp, cf, f).status
    if gate != OK:
        return _bad(gate)
    Vnet, Vm, theta = _polar(vnet, vm)
    w = 2.0 * math.pi * f
    vj2 = Vnet * Vnet + Vm * Vm - 2.0 * Vnet * Vm * math.cos(theta)  # A1-1
    if not vj2 > 0.0:
        return _bad(SQRT_DOMAIN)
    Vj = math.sqrt(vj2)
    s = (Vnet / Vj) * (math.cos(theta) if printed else math.sin(theta))  # A1-3 (printed: cos)
    psi = _asin(s)
    if psi is None:
        return _bad(ASIN_DOMAIN)
    zeta = math.pi / 2.0 - psi  # A1-4
    Im = Vm / rm  # A1-5
    It = Vj * (w * ct)  # A1-6
    ia2 = Im * Im + It * It - 2.0 * Im * It * math.cos(theta if printed else zeta)  # A1-7
    if not ia2 > 0.0:
        return _bad(ZERO_CURRENT)
    Ia = math.sqrt(ia2)
    s = (It / Ia) * math.sin(zeta)
    chi = _asin(s)  # A1-8
    if chi is None:
        return _bad(ASIN_DOMAIN)
    alpha = math.pi / 2.0 - zeta - chi  # A1-9
    zc = 1.0 / (w * cf)
    zs = math.hypot(rps, zc)
    Vo = Ia * (zs / (1.0 + zs / rpp))  # A1-10
    gamma = math.atan(rps / zc)  # A1-11
    om = math.pi / 2.0 - gamma  # A1-12
    Ipp = Vo / rpp  # A1-13
    a = _asin((Ipp / Ia) * math.sin(math.pi - om))
    if a is None:
        return _bad(ASIN_DOMAIN)
    rho = om - a  # A1-14
    eta = rho - alpha  # A1-15
    va2 = Vj * Vj + Vo * Vo - 2.0 * Vj * Vo * math.cos(eta)  # A1-16
    if not va2 > 0.0:
        return _bad(SQRT_DOMAIN)
    Va = math.sqrt(va2)
    a = _asin((Vo / Va) * math.sin(eta))
    if a is None:
        return _bad(ASIN_DOMAIN)
    beta = alpha - a  # A1-17
    k = (
        (Va / Ia) * math.sin(beta) * (1.0 / (math.tan(beta) * math.tan(beta)) + 1.0)
        if beta != 0.0
        else INF
    )
    rad = k * k - 4.0 * rs * rs
    if not rad >= 0.0:
        return _bad(SQRT_DOMAIN)
    zca = k / 2.0 + math.sqrt(rad) / 2.0  # A1-18
    ca = 1.0 / (2.0 * math.pi * f * zca) if zca != 0.0 else INF  # A1-19
    if not (ca > 0.0 and math.isfinite(ca)):
        return _bad(NOT_CAPACITIVE)
    return Solution(ca, rs, INF, 0.0, OK)


def solve_a1_printed(vnet, vm, rm, ct, rs, rps, rpp, cf, f) -> Solution:
    """Eqs. A1-1 ... A1-19 exactly as printed (cos theta in A1-3, theta in A1-7)."""
    return _a1_chain(vnet, vm, rm, ct, rs, rps, rpp, cf, f, printed=True)


def solve_a1(vnet, vm, rm, ct, rs, rps, rpp, cf, f) -> Solution:
    """A1 with A1-3 (sin theta) and A1-7 (zeta) corrected; A1-10/14 and A1-18 as printed."""
    return _a1_chain(vnet, vm, rm, ct, rs, rps, rpp, cf, f, printed=False)


def solve_a1_exact(vnet, vm, rm, ct, rs_unused, rps, rpp, cf, f) -> Solution:
    """The A1 chain, corrected and exact, in real arithmetic with angles as (cos, sin) pairs.

    Each step computes the quantity of the same A1 equation; triangles are solved by
    projection (law of sines and law of cosines in one stable form), the supply impedance
    is the exact parallel combination, and A1-18 is replaced by ``Xca = (Va/Ia) sin(beta)``
    (A1-18's '+' root is wrong when Rs > Xca). Returns Ca and Rs = (Va/Ia) cos(beta).
    """
    st = _screen(vnet, vm)
    if st != OK:
        return _bad(st)
    w = 2.0 * math.pi * f
    Vnet, Vm = abs(vnet), abs(vm)
    p = vm * vnet.conjugate()
    c_th, s_th = p.real / (Vnet * Vm), p.imag / (Vnet * Vm)  # cos, sin of theta
    # A1-1, A1-3, A1-4: project the triangle Vnet = Vm + Vj on Vm and its normal.
    x, y = Vnet * s_th, Vnet * c_th - Vm
    Vj = math.sqrt(x * x + y * y)
    c_ze, s_ze = x / Vj, y / Vj  # zeta = pi/2 - psi
    Im = Vm / rm  # A1-5
    It = Vj * (w * ct)  # A1-6
    # A1-7, A1-8: triangle Im = It + Ia.
    pp, qq = Im - It * c_ze, It * s_ze
    Ia = math.sqrt(pp * pp + qq * qq)
    if Ia == 0.0:
        return _bad(ZERO_CURRENT)
    c_chi, s_chi = pp / Ia, qq / Ia
    # A1-9: alpha = pi/2 - (zeta + chi)
    c_al = s_ze * c_chi + c_ze * s_chi
    s_al = c_ze * c_chi - s_ze * s_chi
    # A1-10 ... A1-14, exact: Vo = Ia |Zsup|, Ia leads Vo by rho = -arg Zsup.
    zsup = supply_impedance(rps, rpp, cf, f)
    mag = abs(zsup)
    c_rho, s_rho = zsup.real / mag, -zsup.imag / mag
    Vo = Ia * mag
    # A1-15: eta = rho - alpha
    c_et = c_rho * c_al + s_rho * s_al
    s_et = s_rho * c_al - c_rho * s_al
    # A1-16, A1-17: triangle Vj = Vo + Va, projected on Vj and its normal (|Va| = hypot(r, s)).
    r, s = Vj - Vo * c_et, Vo * s_et
    # beta = alpha - arg(Va); Va sin(beta) = s_al r - c_al s, Va cos(beta) = c_al r + s_al s
    xca = (s_al * r - c_al * s) / Ia  # replaces A1-18
    rs_est = (c_al * r + s_al * s) / Ia
    ca = 1.0 / (w * xca) if xca != 0.0 else INF  # A1-19
    if not (ca > 0.0 and math.isfinite(ca)):
        return _bad(NOT_CAPACITIVE)
    return Solution(ca, rs_est, INF, 0.0, OK)


_METHODS = {
    "a1_printed": solve_a1_printed,
    "a1": solve_a1,
    "a1_exact": solve_a1_exact,
}


def solve(
    vnet: Iterable[complex],
    vm: Iterable[complex],
    rm: float,
    ct: float,
    rs: float,
    rps: float,
    rpp: float,
    cf: float,
    f: float,
    method: str = "phasor",
    estimate: str = "rs",
) -> list[Solution]:
    """Solve each ``(vnet, vm)`` pair with ``method``; ``estimate`` applies to ``"phasor"``."""
    out = []
    for a, b in zip(vnet, vm, strict=False):
        a, b = complex(a), complex(b)
        if method == "phasor":
            out.append(
                solve_phasor(a, b, rm, ct, None if estimate == "rs" else rs, rps, rpp, cf, f)
            )
        else:
            out.append(_METHODS[method](a, b, rm, ct, rs, rps, rpp, cf, f))
    return out
