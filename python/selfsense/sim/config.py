"""Configuration dataclasses of the simulator (SI units throughout).

A :class:`SimulationConfig` describes one simulated run: the set-up (a
:class:`selfsense.Board`: network, supply network, clamp, both channels' chains and ADCs,
sample rate, sensing tone), the generator's tones, the HV amplifier model and the noise.
``to_dict()`` gives the plain dict the Rust core (:class:`selfsense._core.Simulator`)
validates; the core names any bad parameter.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import selfsense._core as _core
from selfsense.board import Board

__all__ = [
    "Tone",
    "DDS",
    "IdealSupply",
    "TrekSupply",
    "EmcoSupply",
    "NoiseConfig",
    "SimulationConfig",
    "auto_substeps",
    "TRBDF2_ERROR_CONSTANT",
]

#: Measured steady-state error constant of the integrator: the relative error of the
#: simulated Vm phasor is ≈ ``TRBDF2_ERROR_CONSTANT · (2π f h)²`` with ``h`` the substep
#: when the tones are integrated (``exact_tones=False``, or with DDS; fitted on the seed
#: network at 1 MHz/10 kHz and 40 kHz/1 kHz; see docs/simulator.md).
TRBDF2_ERROR_CONSTANT = 0.032

#: With the tones exact the remaining steady-state error is the measurement chain's
#: (its low-pass is discretised exactly for an input quadratic inside each substep): the
#: relative error of the tone's phasor in ADC codes is ≈ ``CHAIN_ERROR_CONSTANT·(2π f h)³``
#: (5.8e-7 at 1 MHz/10 kHz, 8.8e-6 at 40 kHz/1 kHz, 7.5e-5 at 200 kHz/10 kHz, one substep).
CHAIN_ERROR_CONSTANT = 2.35e-3


#: Relative error allowed on the supply ripple's response when the substep count is chosen
#: automatically (a noise source whose level is known to ±10 % at best): 3 %. At 40 kHz
#: with the 40 kHz ripple of the Trek/EMCO presets this asks for 7 substeps; at 1 MHz for
#: one.
RIPPLE_TOLERANCE = 3e-2


def auto_substeps(
    fs: float, f_max: float, tol: float = 2e-5, limit: int = 32, exact_tones: bool = True
) -> int:
    """Smallest substep count whose predicted phasor error at ``f_max`` is below ``tol``.

    Parameters
    ----------
    fs : float
        ADC sample rate, Hz.
    f_max : float
        Highest frequency whose phasor must be accurate (the sensing tone), Hz.
    tol : float
        Relative error allowed, default 2e-5 (50× below 0.1 %).
    limit : int
        Largest count returned (the core accepts 1-32).
    exact_tones : bool
        Whether the tones' response is carried in closed form (then only the chain's
        third-order error applies, :data:`CHAIN_ERROR_CONSTANT`); otherwise the
        integrator's second-order error, :data:`TRBDF2_ERROR_CONSTANT`.

    Returns
    -------
    int
        ``ceil(2π f_max / fs · (C / tol)^(1/p))`` clipped to ``[1, limit]`` (p = 3 with
        exact tones, else 2).
    """
    if f_max <= 0:
        return 1
    wh = 2 * math.pi * f_max / fs
    if exact_tones:
        m = math.ceil(wh * (CHAIN_ERROR_CONSTANT / tol) ** (1 / 3))
    else:
        m = math.ceil(wh * math.sqrt(TRBDF2_ERROR_CONSTANT / tol))
    return max(1, min(limit, m))


@dataclass
class Tone:
    """One generator tone ``amplitude · cos(2π·frequency·t + phase)``.

    Parameters
    ----------
    amplitude : float
        Peak amplitude, V.
    frequency : float
        Frequency, Hz.
    phase : float
        Phase at t = 0, rad.
    """

    amplitude: float
    frequency: float
    phase: float = 0.0


@dataclass
class DDS:
    """DDS quantisation of the generator (AD9833 defaults).

    Parameters
    ----------
    clock : float
        Master clock, Hz.
    acc_bits : int
        Phase-accumulator bits (sets the frequency resolution ``clock / 2**acc_bits``).
    phase_bits : int
        Phase bits into the sine table.
    dac_bits : int
        DAC resolution, bits.
    """

    clock: float = 25e6
    acc_bits: int = 28
    phase_bits: int = 12
    dac_bits: int = 10


@dataclass
class IdealSupply:
    """``vhv = gain · command`` (command in volts for ``gain = 1``).

    Parameters
    ----------
    gain : float
        V/V.
    """

    gain: float = 1.0
    kind: str = field(default="ideal", init=False)


#: The core's defaults of the amplifier models (``Trek::DEFAULT``, ``Emco::DEFAULT``): the
#: dataclasses below take their field defaults from it.
_AMPLIFIERS = _core.amplifier_defaults()


@dataclass
class TrekSupply:
    """Trek 50/12-like HV amplifier.

    Parameters
    ----------
    gain : float
        V/V (5000).
    slew : float
        Slew-rate limit, V/s (350 V/µs).
    bandwidth : float
        First-order small-signal bandwidth, Hz (assumed 20 kHz).
    i_limit : float
        Output-current limit, A (12 mA), applied as a slew limit ``i_limit / C_load``.
    v_max : float
        Output range, V.
    """

    gain: float = _AMPLIFIERS["trek"]["gain"]
    slew: float = _AMPLIFIERS["trek"]["slew"]
    bandwidth: float = _AMPLIFIERS["trek"]["bandwidth"]
    i_limit: float = _AMPLIFIERS["trek"]["i_limit"]
    v_max: float = _AMPLIFIERS["trek"]["v_max"]
    kind: str = field(default="trek", init=False)


@dataclass
class EmcoSupply:
    """EMCO C80-like DC-DC converter (control 0-5 V).

    Parameters
    ----------
    gain : float
        V/V (≈ 1600).
    dead_time : float
        Dead time, s (17-90 ms measured).
    tau_rise : float
        Active rise time constant, s (10-90 % rise = 2.197·tau_rise; 56-122 ms measured).
    tau_fall : float
        Passive fall time constant, s (10-90 % fall 0.4-1.3 s measured).
    v_max : float
        Largest output, V.
    """

    gain: float = _AMPLIFIERS["emco"]["gain"]
    dead_time: float = _AMPLIFIERS["emco"]["dead_time"]
    tau_rise: float = _AMPLIFIERS["emco"]["tau_rise"]
    tau_fall: float = _AMPLIFIERS["emco"]["tau_fall"]
    v_max: float = _AMPLIFIERS["emco"]["v_max"]
    kind: str = field(default="emco", init=False)


#: The simulator's HV amplifier models (their small-signal output network is the board's
#: :class:`selfsense.Supply`).
Amplifier = IdealSupply | TrekSupply | EmcoSupply


@dataclass
class NoiseConfig:
    """Noise sources (all off by default).

    Parameters
    ----------
    seed : int
        Seed of the xoshiro256++ generator (runs are reproducible).
    adc_rms : float or (float, float)
        ADC noise at the ADC pins, V rms: one for both, or a pair in the codes' order
        (Vnet, Vm).
    amp_density : float
        Amplifier input-referred noise density, V/√Hz (shaped by the chain low-pass).
    ripple_frequency : float
        Supply ripple frequency, Hz.
    ripple : sequence of (float, float)
        Supply ripple rms against ``|vhv|``: ``(volts, volts rms)`` points, linear in between.
    lf : sequence of (float, float)
        Low-frequency (0-``lf_cutoff``) supply noise rms against ``|vhv|``, same form.
    lf_cutoff : float
        Corner of the low-frequency supply noise (one pole), Hz.
    supply_scale : float
        Multiplier of both supply noises (load dependence); changeable per block.
    """

    seed: int = 0
    adc_rms: float | tuple = 0.0
    amp_density: float = 0.0
    ripple_frequency: float = 40e3
    ripple: Sequence = ()
    lf: Sequence = ()
    lf_cutoff: float = 2e3
    supply_scale: float = 1.0


@dataclass
class SimulationConfig:
    """One simulated run on one set-up.

    Parameters
    ----------
    board : Board
        The set-up (default: :meth:`Board.seed`): network, supply network, clamp, the Vnet
        and Vm channels' chains and ADCs, the sample rate ``board.fs`` and the sensing
        tone ``board.amplitude`` at ``board.f``. The simulator emits codes in the
        library's channel order (Vnet, Vm).
    tones : sequence of Tone, optional
        Generator tones (Vnet); default: the board's sensing tone.
    substeps : int, optional
        Integration substeps per ADC sample (1-32); default: :func:`auto_substeps` for
        the highest tone (phasor error ≤ 2e-5) and, with ripple on, the ripple's response
        within :data:`RIPPLE_TOLERANCE`.
    offset : float
        Generator DC offset, V.
    dds : DDS, optional
        DDS quantisation of the generator.
    supply : IdealSupply, TrekSupply or EmcoSupply
        HV amplifier model (the command → HV output dynamics; the small-signal output
        network is ``board.supply``).
    noise : NoiseConfig
        Noise sources.
    exact_tones : bool
        Carry the generator tones' response in closed form (the state split of
        ``docs/simulator.md``: the integrator then only integrates the HV-driven part and
        the tones' modulation by Ca(t), Rp(t)), default True. Ignored with ``dds``.
    """

    board: Board = field(default_factory=Board.seed)
    tones: Sequence[Tone] | None = None
    substeps: int | None = None
    offset: float = 0.0
    dds: DDS | None = None
    supply: Amplifier = field(default_factory=IdealSupply)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    exact_tones: bool = True

    @property
    def fs(self) -> float:
        """ADC sample rate, Hz (``board.fs``)."""
        return float(self.board.fs)

    @property
    def resolved_tones(self) -> list[Tone]:
        """The generator tones used (explicit, or the board's sensing tone)."""
        if self.tones is None:
            return [Tone(float(self.board.amplitude), float(self.board.f))]
        return list(self.tones)

    @property
    def resolved_substeps(self) -> int:
        """The substep count used (explicit or automatic)."""
        if self.substeps is not None:
            return int(self.substeps)
        f_max = max((t.frequency for t in self.resolved_tones), default=0.0)
        m = auto_substeps(self.fs, f_max, exact_tones=self.exact_tones and self.dds is None)
        if self.noise.ripple:
            # the supply ripple is integrated (second order): its response to 3 %
            m = max(
                m,
                auto_substeps(
                    self.fs, self.noise.ripple_frequency, tol=RIPPLE_TOLERANCE, exact_tones=False
                ),
            )
        return m

    def to_dict(self) -> dict:
        """The plain dict the core :class:`selfsense._core.Simulator` takes."""
        n = asdict(self.noise)
        n["ripple"] = [tuple(p) for p in self.noise.ripple]
        n["lf"] = [tuple(p) for p in self.noise.lf]
        a = self.noise.adc_rms
        n["adc_rms"] = (float(a), float(a)) if isinstance(a, (int, float)) else tuple(a)
        return {
            "board": self.board,
            "substeps": self.resolved_substeps,
            "exact_tones": bool(self.exact_tones),
            "tones": [(t.amplitude, t.frequency, t.phase) for t in self.resolved_tones],
            "offset": float(self.offset),
            "dds": asdict(self.dds) if self.dds is not None else None,
            "supply": asdict(self.supply),
            "noise": n,
        }
