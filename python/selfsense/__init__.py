"""selfsense: capacitive self-sensing and closed-loop control of soft electrostatic actuators.

The real-time kernels live in the Rust extension :mod:`selfsense._core`; this package adds
the Python layer (reference implementations, simulation, calibration, command line).
All quantities are SI: hertz, seconds, volts, amperes, ohms, farads.
"""
from selfsense._core import PhaseDetector, SelfsenseError, __version__
from selfsense.demod import demodulate
from selfsense._core import Simulator
from selfsense import sim

__all__ = ["PhaseDetector", "SelfsenseError", "demodulate", "__version__"]
__all__ += ["Simulator", "sim"]
