"""Pure-Python twin of the fused pipeline (``crates/selfsense-core/src/pipeline.rs``).

Composes the other references: :class:`~selfsense.reference.demod.ReferencePhaseDetector`,
:func:`~selfsense.reference.solve.solve_phasor`, a polynomial calibration, the reference
first-order low-pass and PID. No chain de-embedding (samples are volts, or codes of one
scale on both channels, which Ca does not depend on). SI units.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from selfsense.reference.control import ReferenceLowPass1, ReferencePid
from selfsense.reference.demod import ReferencePhaseDetector
from selfsense.reference.solve import solve_phasor


class ReferencePipeline:
    """Reference pipeline for one actuator (phasor solve, lossless dielectric).

    Parameters
    ----------
    f, fs : float
        Sensing frequency and sample rate, Hz.
    window_length : int
        Window, samples; one update per window (hop = window).
    circuit : tuple
        ``(rm, ct, rs, rp)``.
    supply : tuple
        ``(rps, rpp, cf)``.
    poly : sequence of float
        Calibration ``x = sum p[k] * Ca**k``.
    filter_cutoff : float
        Low-pass corner, Hz.
    pid : dict
        ``kp``, ``ki``, ``kd`` and other :class:`~selfsense.reference.control.ReferencePid`
        keywords.
    """

    def __init__(
        self, f, fs, window_length, circuit, supply, poly: Sequence[float], filter_cutoff, pid
    ):
        self.det = ReferencePhaseDetector(f, fs, window_length)
        self.f = f
        self.circuit, self.supply = circuit, supply
        self.poly = list(poly)
        dt = window_length / fs
        self.lp = ReferenceLowPass1(filter_cutoff, dt)
        kw = dict(pid)
        self.pid = ReferencePid(kw.pop("kp"), kw.pop("ki"), kw.pop("kd"), dt, **kw)
        self.setpoint = math.nan

    def process(self, rows) -> list[tuple[float, float]]:
        """Feed samples shaped ``(n, 2)`` (Vnet, Vm); return ``(ca, command)`` per completed window."""
        out = []
        rm, ct, _rs, _rp = self.circuit
        rps, rpp, cf = self.supply
        for vnet, vm in self.det.process(rows):
            s = solve_phasor(vnet, vm, rm, ct, None, rps, rpp, cf, self.f)
            x = (
                sum(c * s.ca**k for k, c in enumerate(self.poly))
                if math.isfinite(s.ca)
                else math.nan
            )
            xf = self.lp.step(x) if math.isfinite(x) else math.nan
            out.append((s.ca, self.pid.step(self.setpoint, xf).u))
        return out
