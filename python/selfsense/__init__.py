"""selfsense: capacitive self-sensing and closed-loop control of soft electrostatic actuators.

The real-time kernels live in the Rust extension :mod:`selfsense._core`; this package adds
the Python layer (reference implementations, simulation, calibration, command line).
All quantities are SI: hertz, seconds, volts, amperes, ohms, farads.
"""
from selfsense._core import PhaseDetector, SelfsenseError, __version__
from selfsense.controllers import Biquad, LowPass1, Pid, PidFlags
from selfsense.demod import demodulate

__all__ = [
    "Biquad",
    "LowPass1",
    "PhaseDetector",
    "Pid",
    "PidFlags",
    "SelfsenseError",
    "demodulate",
    "__version__",
]

from selfsense._core import CalibrationMap  # noqa: E402
from selfsense.align import Alignment, AlignmentError, align  # noqa: E402
from selfsense.calibration import Calibration, fit, select_model  # noqa: E402
from selfsense.io_csv import Recording, load_emco_c80  # noqa: E402

__all__ += [
    "Alignment",
    "AlignmentError",
    "Calibration",
    "CalibrationMap",
    "Recording",
    "align",
    "fit",
    "load_emco_c80",
    "select_model",
]
