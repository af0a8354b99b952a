"""Faults the field sees, as the pipeline's health monitor reports them.

With ``build_pipeline(..., health=HealthConfig())`` every record of
:meth:`selfsense.pipeline.Pipeline.process` carries a fault word (the ``faults`` field of
:func:`selfsense.pipeline.records`); :class:`Fault` decodes it. The monitor runs in the
Rust core (``crates/selfsense-core/src/health/``) on what the pipeline has per window:
the raw samples' minimum, maximum, mean, rail count and runs of equal samples, the
phasors (the transducer impedance ``Zt = Va/Ia`` at the first tone) of the window and of
its tail (its last tone period, so a fault is named by the window it starts in or the
next), the solve or multi-tone fit, a short history (capacitance jumps, a baseline of Rs,
a baseline of Ca at 0 V command) and the junction's DC balance (what leaked through the
dielectric under HV: ``LEAK``; with one tone it also tells an Rs rise from a loss).

Under control, faults in :attr:`HealthConfig.safe_mask` put the loop in its safe state:
the HV command ramps to zero at :attr:`HealthConfig.ramp_rate` and the PID integrator is
frozen; the loop resumes bumplessly once the faults clear (``latch=False``) or after
``Pipeline.clear_latch()`` (``latch=True``, the default).

For example:

>>> from selfsense.health import Fault
>>> Fault(64 | 32768)
<Fault.BREAKDOWN|SAFE_STATE: 32832>
>>> Fault.names(64 | 16)
['OPEN', 'BREAKDOWN']
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import IntFlag
from typing import TYPE_CHECKING

import numpy as np

import selfsense._core as _core

__all__ = ["Fault", "HealthConfig", "fault_counts"]


class Fault(IntFlag):
    """Bits of the fault word.

    Attributes
    ----------
    CLIPPED
        A channel spent ``clip_fraction`` of the window's new samples at an ADC rail.
    STUCK
        A channel's samples spanned at most ``stuck_span`` V over the window, or for a run
        of ``stuck_periods`` tone periods off the ADC rails (stuck or dead channel).
    LOST_SAMPLES
        The window overlaps samples declared lost with ``Pipeline.gap(n)``.
    HV_TRANSIENT
        A burst on the Vm channel: a sample off the model (the previous window's tones at
        their absolute phase on a baseline low-passed at a quarter of the tone) by more
        than ``transient_crest`` × the tone amplitude (an HV step through the transducer
        into the junction, the Zener clamp conducting).
    OPEN
        The transducer admittance is below that of ``open_ca`` (disconnected).
    SHORT
        The transducer impedance is below ``short_impedance``.
    BREAKDOWN
        Loss tangent ``G/(ωCa)`` above ``max_tan_delta`` (Rp collapsed), or a capacitance
        jump beyond ``jump_factor`` × its running mean (spurious noise).
    ELECTRODE
        Rs risen more than ``rs_rise`` above its baseline (electrode degradation); with one
        tone, a loss tangent above ``max_tan_delta`` that does not conduct at DC under HV
        (``dc_loss_fraction``).
    DRIFT
        Ca at 0 V command off its 0 V baseline by more than ``drift_fraction``
        (space charge / charge retention).
    LEAK
        A DC leak through the dielectric under HV: the charge that entered the junction
        (mean Vm over Rm) less the change of Ca·V, over the last 1 to ``leak_windows``
        windows, above (``leak_conductance`` × ``|V|`` + ``leak_current``) × their time +
        ``leak_charge`` × Ca·``|V|``.
    SAFE_STATE
        The loop is in its safe state.
    """

    # the members are the core's bits (``_core.FAULT_BITS``), not written here again
    _ignore_ = ["_members", "_name", "_bit"]
    _members = vars()
    for _name, _bit in _core.FAULT_BITS:
        _members[_name] = _bit

    if TYPE_CHECKING:  # the names, for type checkers only (tests/test_faults.py checks them)
        CLIPPED: Fault
        STUCK: Fault
        LOST_SAMPLES: Fault
        HV_TRANSIENT: Fault
        OPEN: Fault
        SHORT: Fault
        BREAKDOWN: Fault
        ELECTRODE: Fault
        DRIFT: Fault
        LEAK: Fault
        SAFE_STATE: Fault

    @classmethod
    def names(cls, word: int) -> list[str]:
        """Names of the bits set in ``word``, in bit order.

        Parameters
        ----------
        word : int
            A fault word.

        Returns
        -------
        list of str
        """
        return [f.name for f in cls if int(word) & f and f.name is not None]


#: The core's ``HealthConfig::default()``, by field name: the defaults of :class:`HealthConfig`.
_DEFAULTS = _core.health_defaults()


@dataclass(frozen=True)
class HealthConfig:
    """Thresholds of the health monitor and its safe state (SI units; the core validates
    every field and names a bad one).

    Parameters
    ----------
    clip_fraction : float
        Fraction of a window's new samples at an ADC rail that flags ``CLIPPED``
        (0 < value <= 1; rails are known for channels with a chain).
    stuck_span : float
        Largest peak-to-peak span of a window's new samples that flags ``STUCK``, V at the
        ADC input (volts at the network for channels without a chain).
    stuck_periods : float
        A run of consecutive samples of one channel within ``stuck_span`` of each other,
        off the ADC rails, lasting this many periods of tone 0 flags ``STUCK``
        (dimensionless, > 0; ``inf``: off; counted in whole groups of four samples, so a
        frozen stretch is named once it is up to 3 samples longer). A live channel cannot stay a quarter period
        within a span below 0.29 × its tone amplitude (``1 − cos 45°``).
    transient_crest : float
        Largest deviation of a Vm sample from the model, over the tones' summed
        amplitude (the larger of the model's and the window's own), above which the
        window is an ``HV_TRANSIENT`` (dimensionless).
    open_ca : float
        Capacitance whose admittance bounds an ``OPEN`` transducer, F.
    short_impedance : float
        Transducer impedance magnitude below which it is a ``SHORT``, Ω.
    max_tan_delta : float
        Loss tangent above which the dielectric has broken down (dimensionless).
    tail_periods : float
        Length of each window's tail judged on its own for ``OPEN``, ``SHORT`` and
        ``BREAKDOWN``, in periods of tone 0 (dimensionless, > 0, at most the hop;
        ``inf``: off): the last ``tail_periods`` periods of a window, when they hold no
        transient or rail sample, give rectangular-window phasors of their own. One tone
        only.
    tail_residual : float
        Largest rms of a tail's samples about its own fit (mean, slope, tone 0), over the
        fitted tone amplitude, for the tail to be judged (dimensionless): a transient or a
        clamp in the tail leaves a residual the fit cannot absorb.
    leak_conductance : float
        DC conductance of the dielectric above which ``LEAK`` fires, S (``inf``: off). Per
        window the charge that entered the junction (mean Vm from the previous window's
        centre to this one's, over Rm, times the period) less the change of Ca·V (the
        pipeline's Ca, the HV command as V) is what leaked; summed over the last n = 1 to
        ``leak_windows`` windows it must exceed (``leak_conductance`` × ``|V|`` +
        ``leak_current``) × n·dt + ``leak_charge`` × Ca·``|V|``. Judged under HV
        (``|V|`` > ``zero_command``) in windows clean of sample-level faults.
    leak_charge : float
        Charge floor of the leak test as a fraction of the transducer's charge Ca·``|V|``
        (dimensionless): the balance's noise is the per-window Ca noise times V, plus the
        drive's and the supply's own.
    leak_current : float
        Current floor of the leak test, A: the Vm channel's DC offset and noise over Rm
        that are not proportional to the charge.
    leak_windows : int
        Most windows the leak test sums (1 to 32): the Ca noise telescopes in the sum, so
        a leak n windows old is tested against an n times lower current floor.
    dc_loss_fraction : float
        With one tone, a loss (tan δ above ``max_tan_delta``) that starts in a window whose
        DC balance shows no conduction (one-window leaked charge below the floor
        ``leak_charge`` × Ca·``|V|`` + ``leak_current`` × dt) although ``dc_loss_fraction``
        × its AC conductance × ``|V|`` × dt would be above it is an Rs rise: ``ELECTRODE``
        instead of ``BREAKDOWN`` while the loss lasts (dimensionless, 0 <= value < 1; 0: off). Not separable at 0 V, nor
        when the loss starts with a transient (then ``BREAKDOWN``).
    jump_factor : float
        Window-to-window ``|ΔCa|`` above this × its running mean (plus the floor) flags
        ``BREAKDOWN`` (``inf``: off, the default).
    jump_floor : float
        Floor of the jump threshold, as a fraction of Ca.
    rs_rise : float
        Rise of Rs above its baseline that flags ``ELECTRODE``, Ω (``inf``: off, the
        default; with several tones it must also exceed 4 σ of the fitted Rs).
    drift_fraction : float
        Relative offset of Ca at 0 V from its 0 V baseline that flags ``DRIFT``.
    zero_command : float
        Largest ``|HV command|`` that counts as 0 V, V.
    drift_settle : float
        Time at 0 V before Ca is compared with the 0 V baseline, s.
    baseline_windows : int
        Windows averaged into each baseline.
    clear_windows : int
        A fault bit clears on the ``clear_windows``-th consecutive window clean of it
        (recovery, e.g. after the dielectric self-heals; 1: set only in the windows that
        fire it).
    hold_mask : Fault
        Faults whose windows are not fed to the filter and controller (command held for
        the windows in which they fire).
    safe_mask : Fault
        Faults that put the loop in its safe state.
    ramp_rate : float
        Rate at which the safe state ramps the HV command to zero, V/s (``inf``: at once).
    latch : bool
        Stay in the safe state until ``Pipeline.clear_latch()`` (else resume when the
        faults clear).
    """

    clip_fraction: float = _DEFAULTS["clip_fraction"]
    stuck_span: float = _DEFAULTS["stuck_span"]
    stuck_periods: float = _DEFAULTS["stuck_periods"]
    transient_crest: float = _DEFAULTS["transient_crest"]
    open_ca: float = _DEFAULTS["open_ca"]
    short_impedance: float = _DEFAULTS["short_impedance"]
    max_tan_delta: float = _DEFAULTS["max_tan_delta"]
    tail_periods: float = _DEFAULTS["tail_periods"]
    tail_residual: float = _DEFAULTS["tail_residual"]
    leak_conductance: float = _DEFAULTS["leak_conductance"]
    leak_charge: float = _DEFAULTS["leak_charge"]
    leak_current: float = _DEFAULTS["leak_current"]
    leak_windows: int = _DEFAULTS["leak_windows"]
    dc_loss_fraction: float = _DEFAULTS["dc_loss_fraction"]
    jump_factor: float = _DEFAULTS["jump_factor"]
    jump_floor: float = _DEFAULTS["jump_floor"]
    rs_rise: float = _DEFAULTS["rs_rise"]
    drift_fraction: float = _DEFAULTS["drift_fraction"]
    zero_command: float = _DEFAULTS["zero_command"]
    drift_settle: float = _DEFAULTS["drift_settle"]
    baseline_windows: int = _DEFAULTS["baseline_windows"]
    clear_windows: int = _DEFAULTS["clear_windows"]
    hold_mask: Fault = field(default=Fault(_DEFAULTS["hold_mask"]))
    safe_mask: Fault = field(default=Fault(_DEFAULTS["safe_mask"]))
    ramp_rate: float = _DEFAULTS["ramp_rate"]
    latch: bool = _DEFAULTS["latch"]

    def to_dict(self) -> dict:
        """The plain dict the core ``Pipeline(health=...)`` takes."""
        d = asdict(self)
        d["hold_mask"] = int(self.hold_mask)
        d["safe_mask"] = int(self.safe_mask)
        return d


def fault_counts(faults: np.ndarray) -> dict[str, int]:
    """Windows carrying each fault bit.

    Parameters
    ----------
    faults : ndarray of int
        Fault words, one per window (``records(...)["faults"]``).

    Returns
    -------
    dict of str to int
        Bit name → number of windows with it set (bits never set are left out).
    """
    w = np.asarray(faults, dtype=np.int64)
    out = {str(f.name): int(np.count_nonzero(w & f)) for f in Fault}
    return {k: v for k, v in out.items() if v}
