"""Closed-loop control through self-sensing: the harness of seed Fig. 1c / 7, references,
metrics, and the seed's experiment with a table of ours beside the paper's.

The controllers themselves (:class:`~selfsense.Pid`, :class:`~selfsense.LowPass1`) run in
the Rust core (:mod:`selfsense.control.controllers`).
"""

from selfsense.control.loop import (
    SEED_GAINS,
    Amplifier,
    ClosedLoop,
    LoopConfig,
    LoopResult,
    SensingSource,
)
from selfsense.control.metrics import StepInfo, sine_lag, step_info, tracking_error
from selfsense.control.references import ramp, sine, steps

__all__ = [
    "SEED_GAINS",
    "Amplifier",
    "ClosedLoop",
    "LoopConfig",
    "LoopResult",
    "SensingSource",
    "StepInfo",
    "ramp",
    "sine",
    "sine_lag",
    "step_info",
    "steps",
    "tracking_error",
]
