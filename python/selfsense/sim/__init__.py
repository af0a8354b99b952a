"""Time-domain simulation of the self-sensing set-up (seed Fig. 1d / S1).

The per-sample network stepping runs in the Rust core (:class:`selfsense._core.Simulator`);
this package describes the set-up (:class:`SimulationConfig` and its parts, SI units),
HV waveforms, supply and noise presets, streams long runs block by block
(:func:`stream`), replays measured supply recordings (:func:`ripple_replay`), and closes
the loop back through the detector (:func:`phasors_from_codes`, :func:`round_trip`).

For example:

>>> from selfsense import sim
>>> cfg = sim.seed_board()
>>> run = sim.simulate(cfg, 0.01, ca=200e-12, record=True)
>>> run.codes.shape
(400, 2)
"""

from selfsense._core import Simulator
from selfsense.board import Board
from selfsense.sim import waveforms
from selfsense.sim.config import (
    CHAIN_ERROR_CONSTANT,
    DDS,
    TRBDF2_ERROR_CONSTANT,
    EmcoSupply,
    IdealSupply,
    NoiseConfig,
    SimulationConfig,
    Tone,
    TrekSupply,
    auto_substeps,
)
from selfsense.sim.presets import (
    EMCO_LF_RMS,
    EMCO_RIPPLE_RMS,
    PAPER_NOISE_FIT,
    board_noise,
    emco,
    emco_c80_noise,
    emco_noise,
    paper_noise,
    quiet,
    seed_board,
    trek,
    trek_noise,
    upgrade_board,
)
from selfsense.sim.ripple import read_lvm, read_psu_ripple, ripple_replay
from selfsense.sim.run import (
    Block,
    RoundTrip,
    ac_solution,
    phasors_from_codes,
    project_solve,
    round_trip,
    simulate,
    stream,
    substeps_for,
)

__all__ = [
    "Board",
    "Simulator",
    "SimulationConfig",
    "Tone",
    "DDS",
    "IdealSupply",
    "TrekSupply",
    "EmcoSupply",
    "NoiseConfig",
    "auto_substeps",
    "CHAIN_ERROR_CONSTANT",
    "TRBDF2_ERROR_CONSTANT",
    "EMCO_RIPPLE_RMS",
    "EMCO_LF_RMS",
    "emco_c80_noise",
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
    "read_lvm",
    "read_psu_ripple",
    "ripple_replay",
    "project_solve",
    "Block",
    "RoundTrip",
    "ac_solution",
    "phasors_from_codes",
    "round_trip",
    "simulate",
    "stream",
    "substeps_for",
    "waveforms",
]
