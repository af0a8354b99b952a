"""selfsense: capacitive self-sensing and closed-loop control of soft electrostatic actuators.

The real-time kernels live in the Rust extension :mod:`selfsense._core`; this package adds
the Python layer (reference implementations, simulation, calibration, command line).
All quantities are SI: hertz, seconds, volts, amperes, ohms, farads.

The functions ``selfsense.identify.identify`` and ``selfsense.design.design`` are not
re-exported here: the names would shadow their modules.
"""

from selfsense._core import CalibrationMap, PhaseDetector, SelfsenseError, __version__
from selfsense.align import Alignment, AlignmentError, align
from selfsense.board import Board, Clamp
from selfsense.calibration import Calibration, fit, select_model
from selfsense.chain import Adc, Chain
from selfsense.circuit import Circuit, Supply
from selfsense.compensation import (
    BilinearCalibration,
    FixtureCalibration,
    fit_bilinear,
    fit_fixture,
)
from selfsense.control.controllers import Biquad, LowPass1, Pid, PidFlags
from selfsense.demod import demodulate
from selfsense.design import Design, NoiseBound, noise_bound, sensitivity
from selfsense.errors import (
    AllocationError,
    NonPhysicalError,
    OverflowRangeError,
    ParameterError,
    ParameterTypeError,
    ShapeError,
    StateError,
    UnknownNameError,
)
from selfsense.identify import FitStatus, Identification, identify_impedance
from selfsense.io.tables import load_emco_c80
from selfsense.solve import (
    METHODS,
    ForwardResult,
    Solution,
    SolveStatus,
    forward,
    solve_capacitance,
    solve_condition,
)
from selfsense.transducers import (
    CircularDea,
    FoldedHasel,
    HaselArm,
    PeanoHasel,
    StretchSensor,
    Transducer,
    weight,
)

__all__ = [
    "METHODS",
    "Adc",
    "AllocationError",
    "Alignment",
    "AlignmentError",
    "BilinearCalibration",
    "Board",
    "Biquad",
    "Calibration",
    "CalibrationMap",
    "Chain",
    "Circuit",
    "CircularDea",
    "Clamp",
    "Design",
    "FitStatus",
    "FixtureCalibration",
    "FoldedHasel",
    "ForwardResult",
    "HaselArm",
    "Identification",
    "LowPass1",
    "NoiseBound",
    "NonPhysicalError",
    "OverflowRangeError",
    "ParameterError",
    "ParameterTypeError",
    "PeanoHasel",
    "PhaseDetector",
    "Pid",
    "PidFlags",
    "SelfsenseError",
    "ShapeError",
    "Solution",
    "SolveStatus",
    "StateError",
    "StretchSensor",
    "Supply",
    "Transducer",
    "UnknownNameError",
    "__version__",
    "align",
    "demodulate",
    "fit",
    "fit_bilinear",
    "fit_fixture",
    "forward",
    "identify_impedance",
    "load_emco_c80",
    "noise_bound",
    "select_model",
    "sensitivity",
    "solve_capacitance",
    "solve_condition",
    "weight",
]

# simulator
from selfsense import sim  # noqa: E402
from selfsense._core import Simulator  # noqa: E402

__all__ += ["Simulator", "sim"]
