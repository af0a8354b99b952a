"""selfsense: capacitive self-sensing and closed-loop control of soft electrostatic actuators.

The real-time kernels live in the Rust extension :mod:`selfsense._core`; this package adds
the Python layer (reference implementations, simulation, calibration, command line).
All quantities are SI: hertz, seconds, volts, amperes, ohms, farads.
"""
from selfsense._core import PhaseDetector, SelfsenseError, __version__
from selfsense.circuit import Circuit, Supply
from selfsense.controllers import Biquad, LowPass1, Pid, PidFlags
from selfsense.demod import demodulate
from selfsense.solve import (
    METHODS,
    ForwardResult,
    Solution,
    SolveStatus,
    forward,
    solve_capacitance,
    solve_condition,
)

__all__ = [
    "METHODS",
    "Biquad",
    "Circuit",
    "ForwardResult",
    "LowPass1",
    "PhaseDetector",
    "Pid",
    "PidFlags",
    "SelfsenseError",
    "Solution",
    "SolveStatus",
    "Supply",
    "__version__",
    "demodulate",
    "forward",
    "solve_capacitance",
    "solve_condition",
]

from selfsense.chain import Adc, Chain
from selfsense.identify import FitStatus, Identification, identify_impedance

# The functions ``identify.identify`` and ``design.design`` are deliberately not re-exported
# here: the names would shadow their modules (``selfsense.design.noise_bound`` must work).
__all__ += ["Adc", "Chain", "FitStatus", "Identification", "identify_impedance"]

from selfsense.design import Design, NoiseBound, noise_bound, sensitivity

__all__ += ["Design", "NoiseBound", "noise_bound", "sensitivity"]

from selfsense.fixture import BilinearCalibration, FixtureCalibration, fit_bilinear, fit_fixture

__all__ += ["BilinearCalibration", "FixtureCalibration", "fit_bilinear", "fit_fixture"]
