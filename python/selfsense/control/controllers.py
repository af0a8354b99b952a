"""Controllers and small filters of the control loop (kernels in the Rust core).

:class:`Pid`, :class:`LowPass1` and :class:`Biquad` run in :mod:`selfsense._core`;
:class:`PidFlags` names the status bits a :class:`Pid` step reports. Units are SI: the
PID's ``dt`` and ``tf`` in seconds, ``ki`` in 1/s, ``kd`` in s; filter corners in Hz.
"""

from __future__ import annotations

import enum
from typing import TYPE_CHECKING

from selfsense._core import PID_FLAGS, Biquad, LowPass1, Pid

__all__ = ["Biquad", "LowPass1", "Pid", "PidFlags"]


class PidFlags(enum.IntFlag):
    """Status bits of a :class:`Pid` step (``Pid.flags``, the ``flags`` array of ``Pid.run``).

    Attributes
    ----------
    SATURATED
        The unlimited output exceeded ``out_min``/``out_max`` and was clamped.
    SLEW_LIMITED
        The output change was limited by the slew rate.
    INTEGRAL_CLAMPED
        The integral term was clamped to ``int_min``/``int_max``.
    NAN_HOLD
        A non-finite input (or a step whose arithmetic overflowed): the last output was
        held and the state left unchanged.
    MANUAL
        The controller is in manual mode.
    """

    # the members are the core's bits (``_core.PID_FLAGS``), not written here again
    _ignore_ = ["_members", "_name", "_bit"]
    _members = vars()
    for _name, _bit in PID_FLAGS:
        _members[_name] = _bit

    if TYPE_CHECKING:  # the names, for type checkers only (tests/test_control.py checks them)
        SATURATED: PidFlags
        SLEW_LIMITED: PidFlags
        INTEGRAL_CLAMPED: PidFlags
        NAN_HOLD: PidFlags
        MANUAL: PidFlags
