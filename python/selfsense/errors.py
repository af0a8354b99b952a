"""The exceptions selfsense raises: one hierarchy under :class:`SelfsenseError`.

The Rust core reports every error as a value naming the parameter at fault; the binding
maps each kind to one class below (one mapping, in ``crates/selfsense-py/src/error.rs``),
and the Python layer raises the same classes. Every class is also the builtin exception
a caller would expect (``ValueError`` for bad values, ``TypeError`` for wrong types,
``KeyError`` for unknown names, ``MemoryError`` for outputs that cannot be stored), so
existing ``except ValueError`` code keeps working.

========================  ===========================  =====================================
class                     also a                       raised when
========================  ===========================  =====================================
``ParameterError``        ``ValueError``               a scalar or element is out of range,
                                                       NaN/inf, or an unknown option value
``ShapeError``            ``ParameterError``           an array has the wrong length,
                                                       dimension or channel count
``NonPhysicalError``      ``ParameterError``           a measurement no passive network
                                                       can produce
``OverflowRangeError``    ``ParameterError``           a finite input whose result is
                                                       beyond the float64 range
``StateError``            ``ParameterError``           a checkpoint cannot be restored
``ParameterTypeError``    ``SelfsenseError``,          a parameter has the wrong type
                          ``TypeError``
``UnknownNameError``      ``ParameterError``,          a name (preset, method, key) is not
                          ``KeyError``                 one selfsense knows
``AllocationError``       ``SelfsenseError``,          an output sized by the input cannot
                          ``MemoryError``              be allocated
========================  ===========================  =====================================

Every instance carries ``parameter`` (the name as the user spells it, or ``None``),
``value`` (the offending value where there is one) and ``index`` (the flat index of the
offending element of an array, or ``None``).

Examples
--------
>>> from selfsense.errors import ParameterError
>>> try:
...     raise ParameterError("rm = -1 is out of range", parameter="rm", value=-1.0)
... except ValueError as e:
...     print(e.parameter, e.value)
rm -1.0
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "AllocationError",
    "NonPhysicalError",
    "OverflowRangeError",
    "ParameterError",
    "ParameterTypeError",
    "SelfsenseError",
    "ShapeError",
    "StateError",
    "UnknownNameError",
]


class SelfsenseError(Exception):
    """Base class of every exception selfsense raises on purpose.

    Parameters
    ----------
    message : str
        What is wrong, naming the parameter.
    parameter : str or None, optional
        The parameter at fault, as the user spells it.
    value : object, optional
        The offending value, where there is one.
    index : int or None, optional
        Flat index of the offending element of an array.
    """

    def __init__(
        self,
        message: str = "",
        *,
        parameter: str | None = None,
        value: Any = None,
        index: int | None = None,
    ) -> None:
        super().__init__(message)
        self.parameter = parameter
        self.value = value
        self.index = index

    def __reduce__(self) -> Any:
        # keep the attributes across pickling (multiprocessing, dask)
        return (
            _rebuild,
            (type(self), str(self), self.parameter, self.value, self.index),
        )


def _rebuild(
    cls: type[SelfsenseError], message: str, parameter: str | None, value: Any, index: int | None
) -> SelfsenseError:
    return cls(message, parameter=parameter, value=value, index=index)


class ParameterError(SelfsenseError, ValueError):
    """A parameter's value is invalid: out of range, NaN or infinite, or not an allowed
    option. ``parameter`` names it; ``value`` and ``index`` say which value and element."""


class ShapeError(ParameterError):
    """An array has the wrong number of dimensions, rows, samples or channels."""


class NonPhysicalError(ParameterError):
    """A measurement that no passive network can produce (e.g. ``|Vm| >= |Vnet|`` where the
    network forbids it); ``parameter`` is ``"vnet"`` or ``"vm"``."""


class OverflowRangeError(ParameterError):
    """A finite input whose result is beyond the float64 range: there is no finite answer
    to return. ``index`` is the first such element."""


class StateError(ParameterError):
    """A saved state (checkpoint) that cannot be restored: not a checkpoint, corrupted, a
    format version this build does not read, another kind of object's state, or the state
    of a differently configured object. ``parameter`` is ``"state"``."""


class ParameterTypeError(SelfsenseError, TypeError):
    """A parameter has the wrong type (e.g. a string where a number is needed)."""


class UnknownNameError(ParameterError, KeyError):
    """A name selfsense does not know: a preset, a method, a key of a saved set-up."""

    def __str__(self) -> str:
        # KeyError quotes its argument; keep the message as written
        return str(self.args[0]) if self.args else ""


class AllocationError(SelfsenseError, MemoryError):
    """An output whose size follows from the input cannot be allocated; the message names
    the parameter and the size in bytes."""
