"""The Python layer's own checks raise the selfsense exception classes, naming the
parameter (and the value or element where there is one), and stay catchable as the
builtin exception they used to be."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from selfsense._arrays import as_array, broadcast_shapes
from selfsense.errors import (
    ParameterError,
    ParameterTypeError,
    SelfsenseError,
    ShapeError,
    UnknownNameError,
)
from selfsense.io import RecordingError
from selfsense.io.board import encode_frame
from selfsense.reference.demod import ReferencePhaseDetector, window_weights
from selfsense.sim import waveforms
from selfsense.transducers import PeanoHasel, PeanoHaselParams


def test_reference_detector_names_the_parameter_and_value():
    with pytest.raises(ParameterError, match="fs = -1.0 is out of range") as e:
        ReferencePhaseDetector(0.1, -1.0, 10)
    assert (e.value.parameter, e.value.value) == ("fs", -1.0)
    with pytest.raises(ParameterTypeError, match="window_length must be an integer") as e:
        ReferencePhaseDetector(0.1, 1.0, 10.5)
    assert e.value.parameter == "window_length" and isinstance(e.value, TypeError)
    with pytest.raises(UnknownNameError, match="algorithm must be") as e:
        ReferencePhaseDetector(0.1, 1.0, 10, algorithm="fft")
    assert e.value.parameter == "algorithm" and isinstance(e.value, (ValueError, KeyError))
    # the KeyError base does not quote the message
    assert str(e.value) == "algorithm must be 'iq' or 'goertzel', got 'fft'"


def test_reference_detector_channel_and_element_errors():
    det = ReferencePhaseDetector(0.1, 1.0, 10, channels=2)
    with pytest.raises(ShapeError, match="wrong number of channels") as e:
        det.process(np.zeros((4, 3)))
    assert e.value.parameter == "x"
    x = np.zeros((4, 2))
    x[2, 1] = np.nan
    with pytest.raises(ParameterError, match="element 5 is NaN") as e:
        det.process(x)
    assert (e.value.parameter, e.value.index) == ("x", 5)
    with pytest.raises(ParameterError, match="window must be finite") as e:
        window_weights([1.0, np.inf, 1.0], 3)
    assert (e.value.parameter, e.value.index) == ("window", 1)


def test_array_conversion_errors():
    with pytest.raises(ParameterTypeError, match="vm: cannot convert") as e:
        as_array("vm", [1 + 1j], np.float64)
    assert e.value.parameter == "vm"
    with pytest.raises(ParameterError, match="vm: cannot convert") as e:
        as_array("vm", [[1.0], [1.0, 2.0]], np.float64)
    assert e.value.parameter == "vm"
    with pytest.raises(ShapeError, match="do not broadcast") as e:
        broadcast_shapes(("vnet", "vm"), np.zeros(3), np.zeros(4))
    assert e.value.parameter == "vm"


def test_waveform_and_frame_errors():
    with pytest.raises(ParameterError, match="ramp needs t1 > t0") as e:
        waveforms.ramp(0.0, 1.0, 2.0, 1.0)
    assert (e.value.parameter, e.value.value) == ("t1", 1.0)
    with pytest.raises(ParameterError, match="trapezoid needs") as e:
        waveforms.trapezoid(0.0, 1.0, period=1.0, rise=0.1, hold=-0.2, fall=0.1)
    assert (e.value.parameter, e.value.value) == ("hold", -0.2)
    with pytest.raises(UnknownNameError, match="chirp method") as e:
        waveforms.chirp(1.0, 1.0, 2.0, 1.0, method="cubic")
    assert (e.value.parameter, e.value.value) == ("method", "cubic")
    with pytest.raises(ShapeError, match="channels = ") as e:
        encode_frame(0, np.zeros((2, 100), np.int16))
    assert (e.value.parameter, e.value.value) == ("data", 100)
    with pytest.raises(ParameterTypeError, match="cannot be framed") as e:
        encode_frame(0, np.zeros((2, 1), np.float64))
    assert e.value.parameter == "data"


def test_transducer_errors_name_field_and_element():
    with pytest.raises(ParameterError, match="film_thickness must be positive") as e:
        PeanoHaselParams(film_thickness=-1.0)
    assert (e.value.parameter, e.value.value) == ("film_thickness", -1.0)
    act = PeanoHasel()
    with pytest.raises(ParameterError, match="load must be non-negative") as e:
        act.quasi_static(1000.0, np.array([0.1, -0.1]))
    assert (e.value.parameter, e.value.index) == ("load", 1)


def test_errors_pickle_with_their_attributes_and_recording_error_is_a_parameter_error():
    try:
        waveforms.swept(0.0, 1.0, 1.0, 2.0, 3.0, -1.0)
    except ValueError as exc:
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is ParameterError
        assert (back.parameter, back.value, str(back)) == ("duration", -1.0, str(exc))
    else:  # pragma: no cover
        raise AssertionError("swept accepted a negative duration")
    assert issubclass(RecordingError, ParameterError)
    assert issubclass(RecordingError, SelfsenseError) and issubclass(RecordingError, ValueError)
