"""Presets: the seed board, the 1 MHz upgrade, the two supplies, and noise settings.

Figures are the seed paper's and the design notes' (§1, §3); what is assumed is said so.
"""

from __future__ import annotations

from selfsense.board import Board
from selfsense.sim.config import (
    DDS,
    EmcoSupply,
    IdealSupply,
    NoiseConfig,
    SimulationConfig,
    TrekSupply,
)

__all__ = [
    "EMCO_RIPPLE_RMS",
    "seed_board",
    "upgrade_board",
    "trek",
    "emco",
    "quiet",
    "board_noise",
    "emco_noise",
    "trek_noise",
    "paper_noise",
    "PAPER_NOISE_FIT",
    "EMCO_LF_RMS",
    "emco_c80_noise",
]

#: EMCO C80 ripple, (mean HV V, ripple V rms), from the authors' ripple files read through
#: their divider (data/README: 1.63/3.60/5.67/7.15 kV → 11/30/62/675 V rms; the last is the
#: converter oscillating near its limit).
EMCO_RIPPLE_RMS = ((1630.0, 11.0), (3600.0, 30.0), (5670.0, 62.0), (7150.0, 675.0))


#: EMCO C80 output noise below 2 kHz, (mean HV V, V rms), from the same ripple files
#: (0-2 kHz band of each 100 ms record's FFT, through the divider; the 60 Hz mains line is
#: included; 1.63/3.60/5.67/7.15 kV → 1.77/1.89/1.98/16.6 V rms), with 0 V rms at 0 V (the
#: converter does not switch). ``tests/test_experiments_fig4_fig6.py`` recomputes it.
EMCO_LF_RMS = ((0.0, 0.0), (1630.0, 1.77), (3604.0, 1.89), (5674.0, 1.98), (7147.0, 16.64))


def trek(**kw) -> TrekSupply:
    """Trek 50/12-like amplifier.

    Parameters
    ----------
    **kw
        Fields of :class:`TrekSupply` to override (gain, slew, bandwidth, i_limit, v_max).
    """
    return TrekSupply(**kw)


def emco(**kw) -> EmcoSupply:
    """EMCO C80-like converter.

    Parameters
    ----------
    **kw
        Fields of :class:`EmcoSupply` to override (gain, dead_time, tau_rise, tau_fall, v_max).
    """
    return EmcoSupply(**kw)


def quiet() -> NoiseConfig:
    """No noise."""
    return NoiseConfig()


def board_noise(seed: int = 0, board: Board | None = None) -> NoiseConfig:
    """ADC and amplifier noise of a board, no supply noise.

    ADC: 0.5 LSB rms of each channel's converter (assumed: the Teensy's ADC is not
    specified in the paper); amplifier: 8 nV/√Hz (INA129 at G = 1 is ≈ 10-100 nV/√Hz
    output-referred; the low value is an assumption).

    Parameters
    ----------
    seed : int
        Generator seed.
    board : Board, optional
        Whose ADCs (default: the seed board's 12-bit 0-2.5 V converters).
    """
    b = Board.seed() if board is None else board
    return NoiseConfig(
        seed=seed, adc_rms=(0.5 * b.vnet.adc.lsb, 0.5 * b.vm.adc.lsb), amp_density=8e-9
    )


def emco_noise(seed: int = 0, load_scale: float = 1.0, lf_fraction: float = 1e-3) -> NoiseConfig:
    """Board noise plus EMCO C80 supply noise: the measured ripple table at 40 kHz and a
    0-2 kHz supply noise of ``lf_fraction`` × ``|vhv|`` rms (assumed: the paper reports
    "noise with frequencies from 0 Hz to 2 kHz" without its level), both × ``load_scale``.

    Parameters
    ----------
    seed : int
        Generator seed.
    load_scale : float
        Multiplier of the supply noise (load dependence).
    lf_fraction : float
        0-2 kHz supply noise rms as a fraction of ``|vhv|``.
    """
    n = board_noise(seed)
    n.ripple = EMCO_RIPPLE_RMS
    n.lf = ((0.0, 0.0), (8000.0, 8000.0 * lf_fraction))
    n.supply_scale = load_scale
    return n


def emco_c80_noise(
    seed: int = 0,
    *,
    interference_frequency: float | None = None,
    onset: float = 3300.0,
    slope: float = 1e-3,
    v_top: float = 8000.0,
) -> NoiseConfig:
    """Board noise plus the EMCO C80's measured 0-2 kHz output noise (:data:`EMCO_LF_RMS`),
    and optionally a converter oscillation near the sensing frequency above ``onset``.

    The oscillation is the mechanism the seed proposes for the distortion of its Fig. 6
    above 3.3 kV ("larger interfering noise at the same frequency but out of phase with the
    sensing signal"): a sine at ``interference_frequency`` on the HV output whose rms is 0
    up to ``onset`` and grows by ``slope`` V rms per volt above it (up to ``v_top``),
    evaluated on the supply model's output. The onset is the paper's; the growth law and
    its level are assumptions (the unloaded ripple files show such content only near the
    converter's limit: 0.2-0.3 V rms in 0.9-1.1 kHz at 1.6-5.7 kV, 5.0 V rms at 7.15 kV).
    It uses the simulator's ripple oscillator, so the converter's switching ripple is then
    not simulated (the files' ≈ 137 kHz line is unreliable through the uncompensated
    divider; read as recorded, 11-62 V rms, it would hold the board's 13 V Zener clamp in
    conduction, which the real board evidently does not). Its phase is 0 at sample 0
    (``√2·rms·cos(2π f t)``); set the sensing tone's phase to place it against the signal.

    Parameters
    ----------
    seed : int
        Generator seed.
    interference_frequency : float, optional
        Frequency of the oscillation, Hz (None: no oscillation).
    onset : float
        ``|HV|`` at which it starts, V.
    slope : float
        Growth above the onset, V rms per V.
    v_top : float
        ``|HV|`` beyond which it stops growing, V.
    """
    n = board_noise(seed)
    n.lf = EMCO_LF_RMS
    if interference_frequency is not None:
        if not (interference_frequency > 0 and slope >= 0 and v_top > onset >= 0):
            raise ValueError(
                "emco_c80_noise: need interference_frequency > 0 Hz, slope >= 0 V rms/V and "
                f"v_top > onset >= 0 V, got {interference_frequency}, {slope}, {onset}, {v_top}"
            )
        n.ripple_frequency = float(interference_frequency)
        n.ripple = ((float(onset), 0.0), (float(v_top), float(slope) * (v_top - onset)))
    return n


def trek_noise(
    seed: int = 0, load_scale: float = 1.0, lf_fraction: float = 1e-4, ripple_rms: float = 1.0
) -> NoiseConfig:
    """Board noise plus a quiet amplifier's supply noise (assumed levels: the paper gives
    none for the Trek): 0-2 kHz noise of ``lf_fraction`` × ``|vhv|`` rms and a 40 kHz ripple of
    ``ripple_rms`` V rms, both × ``load_scale``.

    Parameters
    ----------
    seed : int
        Generator seed.
    load_scale : float
        Multiplier of the supply noise (load dependence).
    lf_fraction : float
        0-2 kHz supply noise rms as a fraction of ``|vhv|``.
    ripple_rms : float
        40 kHz ripple, V rms.
    """
    n = board_noise(seed)
    n.ripple = ((0.0, ripple_rms),)
    n.lf = ((0.0, 0.0), (10000.0, 10000.0 * lf_fraction))
    n.supply_scale = load_scale
    return n


#: Fitted constants of :func:`paper_noise` (see its docstring and docs/simulator.md §5).
PAPER_NOISE_FIT = {
    "adc_rms": 0.45e-3,  # V rms at each ADC pin (0.74 LSB of the 12-bit 0-2.5 V ADC)
    "lf_per_volt": 0.25 / 5500.0,  # 0-2 kHz supply noise, V rms per V of |vhv|
    "load_slope": 0.36 / 100.0,  # supply-noise reduction per gram of load (0.64 at 100 g)
}


def paper_noise(seed: int = 0, load_g: float = 0.0) -> NoiseConfig:
    """Noise that reproduces the seed paper's reported capacitance noise through the
    paper's own processing.

    Reported (seed §"Sensitivity"): ≈ 1 pF p-p with no HV; with HV on ≈ 100 pF p-p at 0 g
    and ≈ 50 pF at 100 g. Matched on :func:`seed_board` (40 kHz, 1 kHz, 12 V, 12-bit) with
    a Peano-HASEL (``selfsense.PeanoHasel()``, quasi-static Ca: 76.5 pF at 0 V, 2.49 nF at
    5.5 kV and 0 g, 2.11 nF at 5.5 kV and 100 g), a steady 5.5 kV drive, and the paper's
    processing: a 400-sample rectangular DFT (100 Hz updates) and the phasor solve;
    peak-to-peak over 10 s (≈ 1000 estimates). Fitted, in that order: the ADC noise for
    1 pF p-p without HV; the 0-2 kHz supply noise (proportional to ``|vhv|``) for 100 pF p-p at
    0 g; a load factor for 50 pF at 100 g (the paper attributes the drop to a
    load-dependent supply noise; the smaller Ca at 100 g alone gives 78 pF).

    Parameters
    ----------
    seed : int
        Generator seed.
    load_g : float
        Mechanical load on the actuator, g (0-100 fitted; linear in between, clipped
        at 0.1).
    """
    f = PAPER_NOISE_FIT
    scale = max(0.1, 1.0 - f["load_slope"] * load_g)
    return NoiseConfig(
        seed=seed,
        adc_rms=f["adc_rms"],
        lf=((0.0, 0.0), (10000.0, 10000.0 * f["lf_per_volt"])),
        lf_cutoff=2e3,
        supply_scale=scale,
    )


def _board(base: Board, board: Board | None, fs, f, amplitude) -> Board:
    b = base if board is None else board
    changes = {
        k: float(v) for k, v in (("fs", fs), ("f", f), ("amplitude", amplitude)) if v is not None
    }
    return b.replace(**changes) if changes else b


def seed_board(
    fs: float | None = None,
    f: float | None = None,
    amplitude: float | None = None,
    *,
    board: Board | None = None,
    supply=None,
    noise=None,
    dds: bool = False,
    substeps=None,
) -> SimulationConfig:
    """A run on the seed's board (:meth:`selfsense.Board.seed`: 12 V at 1 kHz, 40 kHz,
    Rm 31.1 kΩ, Ct 220 pF, Zener clamp, INA gain 1 (assumed) → 10:1 → 2nd-order 10 kHz
    Butterworth → +1.25 V → 12-bit 0-2.5 V ADC; Vnet × 0.05 through the same filter).

    Parameters
    ----------
    fs, f, amplitude : float, optional
        ADC rate (Hz), sensing frequency (Hz), generator amplitude (V); default the board's.
    board : Board, optional
        Another set-up to start from (default :meth:`selfsense.Board.seed`).
    supply : IdealSupply, TrekSupply or EmcoSupply, optional
        Default: ideal (command in volts).
    noise : NoiseConfig, optional
        Default: none.
    dds : bool
        Quantise the generator as an AD9833 (28-bit accumulator, 12-bit phase, 10-bit DAC).
    substeps : int, optional
        Default: automatic.
    """
    return SimulationConfig(
        board=_board(Board.seed(), board, fs, f, amplitude),
        substeps=substeps,
        dds=DDS() if dds else None,
        supply=supply if supply is not None else IdealSupply(),
        noise=noise if noise is not None else NoiseConfig(),
    )


def upgrade_board(
    fs: float | None = None,
    f: float | None = None,
    amplitude: float | None = None,
    *,
    board: Board | None = None,
    supply=None,
    noise=None,
    substeps=None,
) -> SimulationConfig:
    """A run on the seed's proposed upgrade (:meth:`selfsense.Board.upgrade`): 1 MS/s,
    10 kHz sine, 1 kHz updates; assumed chains: INA gain 1, 10:1 (Vnet 20:1), 2nd-order
    100 kHz Butterworth (a 10 kHz corner would sit on the tone), 16-bit 0-2.5 V ADC.

    Parameters
    ----------
    fs, f, amplitude : float, optional
        ADC rate (Hz), sensing frequency (Hz), generator amplitude (V); default the board's.
    board : Board, optional
        Another set-up to start from (default :meth:`selfsense.Board.upgrade`).
    supply : IdealSupply, TrekSupply or EmcoSupply, optional
        Default: ideal (command in volts).
    noise : NoiseConfig, optional
        Default: none.
    substeps : int, optional
        Default: automatic.
    """
    board = Board.upgrade() if board is None else board
    return seed_board(fs, f, amplitude, board=board, supply=supply, noise=noise, substeps=substeps)
