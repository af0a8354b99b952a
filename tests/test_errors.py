"""The exception hierarchy (``selfsense.errors``): one class per kind of error, raised by
the Rust binding and the Python layer alike, each a builtin exception too, each carrying the
parameter at fault (and the value or element where there is one), each surviving pickling.

Every class is triggered here by a real call, and its message checked word for word.
"""

from __future__ import annotations

import inspect
import pickle
import re

import numpy as np
import pytest
import selfsense
import selfsense.errors as errors
from selfsense import (
    AllocationError,
    CalibrationMap,
    Circuit,
    NonPhysicalError,
    OverflowRangeError,
    ParameterError,
    ParameterTypeError,
    PhaseDetector,
    Pid,
    SelfsenseError,
    ShapeError,
    StateError,
    Supply,
    UnknownNameError,
    _core,
)
from selfsense.pipeline import build_pipeline

CLASSES = [getattr(errors, n) for n in errors.__all__]
CIRCUIT, SUPPLY = Circuit.authors_board(), Supply.authors_firmware()


def raised(f) -> SelfsenseError:
    with pytest.raises(SelfsenseError) as info:
        f()
    return info.value


def test_the_binding_raises_the_python_classes_themselves():
    assert _core.SelfsenseError is errors.SelfsenseError is selfsense.SelfsenseError
    from selfsense._core import SelfsenseError as from_core

    assert from_core is SelfsenseError
    for cls in CLASSES:
        assert getattr(selfsense, cls.__name__) is cls
        assert cls.__name__ in selfsense.__all__


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_every_class_is_documented(cls):
    assert cls.__doc__ and cls.__doc__ == cls.__dict__["__doc__"], cls  # its own docstring
    assert inspect.getdoc(cls).strip()


def test_the_base_class_documents_its_parameters_numpydoc():
    doc = inspect.getdoc(SelfsenseError)
    assert re.search(r"^Parameters\n-{10}$", doc, re.M)
    for p in ("message", "parameter", "value", "index"):
        assert re.search(rf"^{p} : ", doc, re.M), p


@pytest.mark.parametrize(
    "cls,bases",
    [
        (ParameterError, (SelfsenseError, ValueError)),
        (ShapeError, (ParameterError, ValueError)),
        (NonPhysicalError, (ParameterError, ValueError)),
        (OverflowRangeError, (ParameterError, ValueError)),
        (StateError, (ParameterError, ValueError)),
        (ParameterTypeError, (SelfsenseError, TypeError)),
        (UnknownNameError, (ParameterError, ValueError, KeyError)),
        (AllocationError, (SelfsenseError, MemoryError)),
    ],
)
def test_isinstance_relations(cls, bases):
    assert issubclass(cls, Exception)
    for b in bases:
        assert issubclass(cls, b)
    assert not issubclass(cls, TypeError) or cls is ParameterTypeError
    assert not issubclass(cls, MemoryError) or cls is AllocationError


# --- a real trigger per class, with its exact message and attributes ---


def test_parameter_error_out_of_range():
    e = raised(lambda: PhaseDetector(f=-1, fs=1e6, window_length=1000))
    assert type(e) is ParameterError
    assert str(e) == (
        "f = -1 is out of range: requires 0 < f < fs/2 (lower bound 0, upper bound 500000)"
    )
    assert (e.parameter, e.value, e.index) == ("f", -1.0, None)


def test_parameter_error_unknown_option_value():
    e = raised(lambda: Pid(1.0, 1.0, 0.0, 1e-3, anti_windup="sometimes"))
    assert type(e) is ParameterError
    assert str(e) == (
        "anti_windup must be 'conditional', 'back_calculation' or 'none', got \"sometimes\""
    )
    assert e.parameter == "anti_windup"


def test_parameter_error_not_finite_names_the_element():
    det = PhaseDetector(10e3, 1e6, 100)
    x = np.zeros((200, 2))
    x[7, 1] = np.nan
    e = raised(lambda: det.process(x))
    assert type(e) is ParameterError
    assert str(e) == "x must be finite: element 15 is NaN or infinite"
    assert (e.parameter, e.value, e.index) == ("x", None, 15)


def test_shape_error():
    e = raised(lambda: PhaseDetector(10e3, 1e6, 1000).process(np.zeros((10, 3))))
    assert type(e) is ShapeError
    assert str(e) == "x has the wrong number of channels: expected 2, got 3"
    assert (e.parameter, e.index) == ("x", None)


def test_non_physical_error():
    from selfsense import solve_capacitance

    e = raised(lambda: solve_capacitance(1.0, 2.0, CIRCUIT, SUPPLY, 10e3, method="a1"))
    assert type(e) is NonPhysicalError
    assert e.parameter in ("vnet", "vm")
    assert str(e).startswith(f"{e.parameter}: non-physical measurement: ")


def test_overflow_range_error():
    m = CalibrationMap.exponential(0.0, 1.0, 1000.0)
    e = raised(lambda: m(np.array([0.0, 1e6])))
    assert type(e) is OverflowRangeError
    assert str(e) == (
        "x: element 1 is finite but its result overflows float64 (beyond ±1.8e308: no finite "
        "answer)"
    )
    assert (e.parameter, e.index) == ("x", 1)


def test_state_error():
    e = raised(lambda: Pid(1.0, 1.0, 0.0, 1e-3).restore(b"junk"))
    assert type(e) is StateError
    assert str(e) == (
        "Pid.restore: state: cannot restore this checkpoint: not a selfsense checkpoint "
        "(no 'SSCK' header)"
    )
    assert e.parameter == "state"


def test_parameter_type_error():
    e = raised(lambda: Pid(1.0, 1.0, 0.0, 1e-3).restore(123))
    assert type(e) is ParameterTypeError and isinstance(e, TypeError)
    assert str(e) == "Pid.restore: state must be bytes (as returned by checkpoint()), got int"
    assert e.parameter == "state"


def test_unknown_name_error():
    e = raised(
        lambda: build_pipeline(
            10e3, 1e6, 1000, circuit=CIRCUIT, supply=SUPPLY, pid=dict(kp=1, ki=1, kd=0, kq=2)
        )
    )
    assert type(e) is UnknownNameError and isinstance(e, KeyError)
    assert str(e) == (
        'pid: unknown parameter "kq"; known: ["kp", "ki", "kd", "tf", "b", "c", "out_min", '
        '"out_max", "int_min", "int_max", "slew", "anti_windup", "tt"]'
    )
    assert e.parameter == "pid"


def test_allocation_error():
    p = build_pipeline(10e3, 1e6, 1000, circuit=CIRCUIT, supply=SUPPLY)
    e = raised(lambda: p.gap(2**63))
    assert type(e) is AllocationError and isinstance(e, MemoryError)
    assert str(e) == (
        "n: the records of 9223372036854775 windows need 1817004291260390675 bytes, which "
        "cannot be allocated; process the stream in blocks"
    )
    assert e.parameter == "n"
    # and the pipeline is unchanged
    assert p.samples_seen == 0


def test_pid_and_pipeline_accept_the_same_anti_windup_names():
    for name, canonical in [
        ("conditional", "conditional"),
        ("clamping", "conditional"),
        ("back_calculation", "back_calculation"),
        ("back-calculation", "back_calculation"),
        ("backcalculation", "back_calculation"),
        ("none", "none"),
    ]:
        assert f"anti_windup='{canonical}'" in repr(Pid(1, 1, 0, 1e-3, anti_windup=name))
        p = build_pipeline(
            10e3, 1e6, 1000, circuit=CIRCUIT, supply=SUPPLY,
            pid=dict(kp=1, ki=1, kd=0, anti_windup=name),
        )  # fmt: skip
        assert pickle.loads(pickle.dumps(p)).__getnewargs_ex__()[1]["pid"]["anti_windup"] == (
            canonical
        )
    with pytest.raises(ParameterError, match="anti_windup must be") as info:
        build_pipeline(
            10e3, 1e6, 1000, circuit=CIRCUIT, supply=SUPPLY,
            pid=dict(kp=1, ki=1, kd=0, anti_windup="sometimes"),
        )  # fmt: skip
    assert info.value.parameter == "anti_windup"


@pytest.mark.parametrize("protocol", range(2, pickle.HIGHEST_PROTOCOL + 1))
def test_pickling_keeps_the_class_message_and_attributes(protocol):
    cases = [
        raised(lambda: PhaseDetector(f=-1, fs=1e6, window_length=1000)),
        raised(lambda: CalibrationMap.exponential(0.0, 1.0, 1000.0)(np.array([0.0, 1e6]))),
        raised(lambda: Pid(1.0, 1.0, 0.0, 1e-3).restore(123)),
        UnknownNameError("preset 'x' is unknown", parameter="preset", value="x"),
    ]
    for e in cases:
        back = pickle.loads(pickle.dumps(e, protocol=protocol))
        assert type(back) is type(e) and str(back) == str(e)
        assert (back.parameter, back.value, back.index) == (e.parameter, e.value, e.index)
