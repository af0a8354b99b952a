"""Invalid input: every bad argument raises ValueError or TypeError naming the parameter,
a rejected block leaves the detector's state as it was, and no Rust panic
(``pyo3_runtime.PanicException``, a ``BaseException``) ever reaches Python."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest
import selfsense
from hypothesis import given
from hypothesis import strategies as st
from numpy.lib.stride_tricks import as_strided
from selfsense import PhaseDetector, SelfsenseError

GOOD = dict(f=10.0, fs=100.0, window_length=10, hop=None, channels=2, algorithm="iq", window=None)


def make(**kwargs: Any) -> PhaseDetector:
    args = GOOD | kwargs
    return PhaseDetector(
        args["f"],
        args["fs"],
        args["window_length"],
        args["hop"],
        args["channels"],
        args["algorithm"],
        args["window"],
    )


def names(param: str) -> re.Pattern[str]:
    """The message names the parameter as a word (``hop``, not ``shop``)."""
    return re.compile(rf"(?<![A-Za-z_]){re.escape(param)}(?![A-Za-z_])")


def test_selfsense_error_is_a_value_error() -> None:
    # the base of the hierarchy; every error of a bad value is a ParameterError, a ValueError
    assert issubclass(selfsense.ParameterError, (SelfsenseError, ValueError))
    assert selfsense.SelfsenseError is SelfsenseError


# ------------------------------------------------------------------ constructor: ranges
# (kwargs, parameter, words of the allowed range the message must contain)
RANGE_CASES = [
    (dict(f=0.0), "f", "0 < f < fs/2"),
    (dict(f=-1.0), "f", "0 < f < fs/2"),
    (dict(f=50.0), "f", "0 < f < fs/2"),  # exactly fs/2 (Nyquist) is excluded
    (dict(f=60.0), "f", "0 < f < fs/2"),
    (dict(f=math.nan), "f", "0 < f < fs/2"),
    (dict(f=math.inf), "f", "0 < f < fs/2"),
    (dict(fs=0.0), "fs", "0 < fs"),
    (dict(fs=-100.0), "fs", "0 < fs"),
    (dict(fs=math.nan), "fs", "0 < fs"),
    (dict(fs=math.inf), "fs", "0 < fs"),
    (dict(window_length=1), "window_length", "2 <= window_length"),
    (dict(window_length=0), "window_length", "2 <= window_length"),
    (dict(window_length=2**31), "window_length", "window_length <= 2^24"),
    (dict(hop=0), "hop", "1 <= hop <= window_length"),
    (dict(hop=11), "hop", "1 <= hop <= window_length"),
    (dict(channels=0), "channels", "1 <= channels"),
    (dict(channels=65537), "channels", "channels <= 65536"),
    (dict(window=("kaiser", -1.0)), "beta", "0 <= beta <= 100"),
    (dict(window=("kaiser", math.nan)), "beta", "0 <= beta <= 100"),
    (dict(window=("kaiser", 101.0)), "beta", "0 <= beta <= 100"),
]


@pytest.mark.parametrize(
    "kwargs, param, rule",
    RANGE_CASES,
    ids=[f"{c[1]}={list(c[0].values())[0]}" for c in RANGE_CASES],
)
def test_out_of_range_parameters_are_named_with_their_range(kwargs, param, rule) -> None:
    with pytest.raises(SelfsenseError) as e:
        make(**kwargs)
    msg = str(e.value)
    assert names(param).search(msg), msg
    assert rule in msg, msg


# (kwargs, exception type, parameter)
BAD_CASES = [
    # integers given as negative numbers, floats, bools, strings, None
    (dict(window_length=-3), ValueError, "window_length"),
    (dict(window_length=2**70), ValueError, "window_length"),
    (dict(window_length=8.0), TypeError, "window_length"),
    (dict(window_length=np.float64(8)), TypeError, "window_length"),
    (dict(window_length=True), TypeError, "window_length"),
    (dict(window_length=np.bool_(True)), TypeError, "window_length"),
    (dict(window_length="8"), TypeError, "window_length"),
    (dict(window_length=None), TypeError, "window_length"),
    (dict(hop=-1), ValueError, "hop"),
    (dict(hop=1.5), TypeError, "hop"),
    (dict(hop=True), TypeError, "hop"),
    (dict(hop="2"), TypeError, "hop"),
    (dict(channels=-1), ValueError, "channels"),
    (dict(channels=2.0), TypeError, "channels"),
    (dict(channels=True), TypeError, "channels"),
    # reals given as something else
    (dict(f=1j), TypeError, "f"),
    (dict(f="10"), TypeError, "f"),
    (dict(f=None), TypeError, "f"),
    (dict(fs="a"), TypeError, "fs"),
    (dict(fs=[100.0]), TypeError, "fs"),
    # algorithm
    (dict(algorithm="fft"), ValueError, "algorithm"),
    (dict(algorithm=""), ValueError, "algorithm"),
    # windows: names and parameters
    (dict(window="triangle"), ValueError, "window"),
    (dict(window="kaiser"), ValueError, "kaiser"),
    (dict(window=("hann", 2.0)), ValueError, "hann"),
    (dict(window=("kaiser",)), TypeError, "window"),
    (dict(window=("kaiser", "a")), TypeError, "beta"),
    (dict(window=object()), TypeError, "window"),
    (dict(window=["a"] * 10), TypeError, "window"),
    # windows: explicit weights
    (dict(window=np.ones(5)), ValueError, "window"),
    (dict(window=[]), ValueError, "window"),
    (dict(window=5.0), ValueError, "window"),
    (dict(window=-np.ones(10)), ValueError, "window"),
    (dict(window=np.r_[np.nan, np.ones(9)]), ValueError, "window"),
    (dict(window=np.r_[np.ones(9), np.inf]), ValueError, "window"),
    (dict(window=np.zeros(10)), ValueError, "window"),
    # too many concurrent windows x channels
    (dict(window_length=2**20, hop=1, channels=100), ValueError, "hop"),
]


@pytest.mark.parametrize(
    "kwargs, exc, param",
    BAD_CASES,
    ids=[f"{c[2]}={list(c[0].values())[0]!r}"[:40] for c in BAD_CASES],
)
def test_bad_parameters_raise_and_name_the_parameter(kwargs, exc, param) -> None:
    with pytest.raises(exc) as e:
        make(**kwargs)
    assert names(param).search(str(e.value)), str(e.value)


@pytest.mark.parametrize("algorithm", [3, 1.5, b"iq"])  # None means the default, "iq"
def test_non_string_algorithm_is_a_type_error_naming_algorithm(algorithm) -> None:
    with pytest.raises(TypeError) as e:
        make(algorithm=algorithm)
    assert names("algorithm").search(str(e.value)), (
        f"message does not name the parameter: {e.value!s}"
    )


def test_window_weights_must_be_one_dimensional() -> None:
    """The error message promises 'a 1-D array of weights'; a (2, 5) array for N = 10 is
    not one and must not be silently flattened."""
    with pytest.raises((ValueError, TypeError)) as e:
        make(window=np.ones((2, 5)))
    assert names("window").search(str(e.value))


def test_valid_edge_parameters_are_accepted() -> None:
    """Boundaries that are inside the allowed ranges (so the checks are not too strict)."""
    make(f=49.999999, window_length=2, hop=1)
    make(window_length=10, hop=10)
    make(window_length=np.int64(10), hop=np.int32(3), channels=np.uint8(1))
    make(window=("kaiser", 0.0))
    make(window=("kaiser", 100.0))
    make(window=np.r_[0.0, np.ones(9)])
    make(f=1e-12, fs=1.0)  # the smallest f/fs accepted (below it f/fs is DC for all purposes)
    with pytest.raises(SelfsenseError, match=r"f >= 1e-12 \* fs"):
        make(f=5e-324, fs=1.0)


# ---------------------------------------------------------------------- process(x)
def fresh(**kwargs: Any) -> PhaseDetector:
    return make(**kwargs)


PROCESS_CASES = [
    # non-finite float samples (flat index of the first one is reported)
    ("nan", lambda: np.r_[np.zeros((5, 2)), [[0.0, np.nan]]], ValueError, ["x", "finite"]),
    (
        "+inf float32",
        lambda: np.r_[np.zeros((5, 2)), [[np.inf, 0]]].astype(np.float32),
        ValueError,
        ["x", "finite"],
    ),
    ("-inf", lambda: np.r_[np.zeros((5, 2)), [[0.0, -np.inf]]], ValueError, ["x", "finite"]),
    (
        "nan in Fortran order",
        lambda: np.asfortranarray(np.r_[np.zeros((5, 2)), [[0.0, np.nan]]]),
        ValueError,
        ["x", "finite"],
    ),
    (
        "nan in a channel list",
        lambda: [np.zeros(5), np.r_[0, 0, np.nan, 0, 0]],
        ValueError,
        ["x", "finite"],
    ),
    # channel count and shape
    ("3 channels", lambda: np.zeros((5, 3)), ValueError, ["x", "channels"]),
    ("1-D for 2 channels", lambda: np.zeros(5), ValueError, ["x", "channels"]),
    ("0 channels", lambda: np.zeros((5, 0)), ValueError, ["channels"]),
    ("3 channel list", lambda: [np.zeros(5)] * 3, ValueError, ["x", "channels"]),
    ("3-D", lambda: np.zeros((5, 2, 1)), ValueError, ["x", "dimensions"]),
    ("0-D", lambda: np.float64(1.0), ValueError, ["x", "dimensions"]),
    (
        "mismatched list lengths",
        lambda: [np.zeros(5), np.zeros(6)],
        ValueError,
        ["x", "same number of samples"],
    ),
    (
        "2-D channel in list",
        lambda: [np.zeros((5, 1)), np.zeros((5, 1))],
        ValueError,
        ["x[0]", "1-D"],
    ),
    ("empty tuple", lambda: (), ValueError, ["x"]),
    # unsupported dtypes
    ("int64", lambda: np.zeros((5, 2), np.int64), TypeError, ["x", "int64"]),
    ("uint64", lambda: np.zeros((5, 2), np.uint64), TypeError, ["x", "uint64"]),
    ("int8", lambda: np.zeros((5, 2), np.int8), TypeError, ["x", "int8"]),
    ("float16", lambda: np.zeros((5, 2), np.float16), TypeError, ["x", "float16"]),
    ("complex128", lambda: np.zeros((5, 2), np.complex128), TypeError, ["x", "complex128"]),
    ("object", lambda: np.zeros((5, 2), object), TypeError, ["x", "object"]),
    ("bool", lambda: np.zeros((5, 2), bool), TypeError, ["x", "bool"]),
    ("big-endian float64", lambda: np.zeros((5, 2), ">f8"), TypeError, ["x", "byte order"]),
    ("big-endian int16", lambda: np.zeros((5, 2), ">i2"), TypeError, ["x", "byte order"]),
    ("string", lambda: "abc", TypeError, ["x"]),
    ("None", lambda: None, TypeError, ["x"]),
    (
        "channels of different dtypes",
        lambda: [np.zeros(5), np.zeros(5, np.float32)],
        TypeError,
        ["x", "dtype"],
    ),
    ("list of int lists (int64)", lambda: [[1, 2], [3, 4]], TypeError, ["x", "int64"]),
]


@pytest.mark.parametrize(
    "label, make_x, exc, words", PROCESS_CASES, ids=[c[0] for c in PROCESS_CASES]
)
def test_bad_blocks_raise_naming_x(label, make_x, exc, words) -> None:
    det = fresh()
    with pytest.raises(exc) as e:
        det.process(make_x())
    msg = str(e.value)
    for w in words:
        assert w in msg, msg
    assert det.samples_seen == 0 and det.windows_emitted == 0


@pytest.mark.parametrize("method", ["outputs_for", "window_start"])
@pytest.mark.parametrize(
    "value, exc",
    [
        (-1, ValueError),
        (1.5, TypeError),
        (True, TypeError),
        ("3", TypeError),
        (None, TypeError),
        (2**64, ValueError),
    ],
)
def test_bad_method_arguments(method: str, value, exc) -> None:
    param = {"outputs_for": "n", "window_start": "k"}[method]
    with pytest.raises(exc) as e:
        getattr(fresh(), method)(value)
    assert names(param).search(str(e.value)), str(e.value)


# ------------------------------------------------------- a rejected block changes nothing
@pytest.mark.parametrize(
    "label, make_x, exc, words", PROCESS_CASES, ids=[c[0] for c in PROCESS_CASES]
)
@pytest.mark.parametrize("algorithm", ["iq", "goertzel"])
def test_rejected_block_leaves_state_unchanged(label, make_x, exc, words, algorithm) -> None:
    """Feed part of a window, a bad block, then the rest: identical (bit for bit) to the
    same good chunks without the bad block in between."""
    rng = np.random.default_rng(0)
    good = rng.standard_normal((95, 2))
    hop = 3
    ref = fresh(algorithm=algorithm, hop=hop, window="hann")
    want = np.concatenate([ref.process(good[:17]), ref.process(good[17:])])
    det = fresh(algorithm=algorithm, hop=hop, window="hann")
    first = det.process(good[:17])
    seen, emitted = det.samples_seen, det.windows_emitted
    with pytest.raises(exc):
        det.process(make_x())
    assert (det.samples_seen, det.windows_emitted) == (seen, emitted)
    got = np.concatenate([first, det.process(good[17:])])
    assert np.array_equal(got, want)


def test_nan_at_the_end_of_a_long_block_emits_nothing() -> None:
    """A NaN in the last sample of a block that would complete many windows: the call fails
    as a whole (no partial outputs, no partial state), for every layout."""
    rng = np.random.default_rng(1)
    good = rng.standard_normal((1000, 2))
    bad = good.copy()
    bad[-1, 1] = np.nan
    for variant in (
        bad,
        np.asfortranarray(bad),
        [bad[:, 0].copy(), bad[:, 1].copy()],
        bad.astype(np.float32),
    ):
        det = fresh(hop=4)
        with pytest.raises(SelfsenseError, match=r"x must be finite: element 1999"):
            det.process(variant)
        assert det.samples_seen == 0 and det.windows_emitted == 0
        np.testing.assert_array_equal(det.process(good), fresh(hop=4).process(good))


# --------------------------------------------------------------- no panic reaches Python
HOSTILE_SCALARS: list[Any] = [
    math.nan,
    math.inf,
    -math.inf,
    0,
    -0.0,
    1,
    -1,
    2,
    3,
    7,
    10,
    2**31,
    2**32,
    2**63 - 1,
    2**63,
    2**64 - 1,
    2**64,
    -(2**63),
    10**30,
    1e308,
    -1e308,
    5e-324,
    1e-300,
    0.5,
    True,
    False,
    None,
    "x",
    "",
    b"x",
    [],
    (),
    object(),
    1j,
    np.float64(np.nan),
    np.int64(-1),
    np.uint64(2**64 - 1),
    np.int8(5),
    np.float32(3.5),
]


class EvilIndex:
    """__index__ raises or returns nonsense."""

    def __init__(self, value: Any) -> None:
        self.value = value

    def __index__(self) -> int:
        if isinstance(self.value, BaseException):
            raise self.value
        return self.value

    def __float__(self) -> float:
        if isinstance(self.value, BaseException):
            raise self.value
        return float(self.value)


HOSTILE_SCALARS += [EvilIndex(RuntimeError("boom")), EvilIndex(2**70), EvilIndex(-5), EvilIndex(4)]

HOSTILE_WINDOWS: list[Any] = [
    None,
    "rect",
    "hann",
    "HANN",
    "flat-top",
    "kaiser",
    "nope",
    ("kaiser", 1e308),
    ("kaiser", -0.0),
    ("kaiser", math.inf),
    ("kaiser", 1, 2),
    ("kaiser", None),
    ("hann", None),
    (1, 2),
    [],
    [0.0],
    np.ones(3),
    np.full(4, 1e308),
    np.full(4, 5e-324),
    np.array([0.0, 0.0, 1e-320, 0.0]),
    np.ones((2, 2)),
    np.array(["a"]),
    {"a": 1},
    b"hann",
]
HOSTILE_ALGOS: list[Any] = ["iq", "goertzel", "GOERTZEL", "table", "x", "", None, 1, b"iq"]


def call_guarded(fn) -> BaseException | None:
    """Run fn; return the exception it raised (any BaseException), None if none."""
    try:
        fn()
    except BaseException as e:  # noqa: BLE001 - PanicException derives from BaseException
        return e
    return None


def assert_no_panic(e: BaseException | None, what: str) -> None:
    if e is None:
        return
    assert type(e).__name__ != "PanicException", f"{what}: Rust panic escaped: {e!r}"
    assert isinstance(e, (ValueError, TypeError, OverflowError)), (
        f"{what}: unexpected {type(e).__name__}: {e!r}"
    )


def too_big(n: Any) -> bool:
    """A *valid* window length that would allocate a lot (2^16 < N <= 2^24): not
    hostile, just slow, so the sweep skips it (none of the pool values is one today)."""
    if isinstance(n, (bool, np.bool_)):
        return False
    try:
        n_i = int(n.__index__())
    except BaseException:  # noqa: BLE001
        return False
    return 2**16 < n_i <= 2**24


@given(
    f=st.sampled_from(HOSTILE_SCALARS),
    fs=st.sampled_from(HOSTILE_SCALARS),
    n=st.sampled_from(HOSTILE_SCALARS),
    h=st.sampled_from(HOSTILE_SCALARS + [None]),
    c=st.sampled_from(HOSTILE_SCALARS + [None]),
    algorithm=st.sampled_from(HOSTILE_ALGOS),
    window=st.sampled_from(HOSTILE_WINDOWS),
)
def test_bad_constructor_arguments_never_panic(f, fs, n, h, c, algorithm, window) -> None:
    if too_big(n):
        return
    e = call_guarded(lambda: PhaseDetector(f, fs, n, h, c, algorithm, window))
    assert_no_panic(
        e, f"PhaseDetector({f!r}, {fs!r}, {n!r}, {h!r}, {c!r}, {algorithm!r}, {window!r})"
    )


def hostile_blocks() -> list[tuple[str, Any]]:
    z = np.zeros((64, 2))
    buf = bytearray(8 * 128 + 1)
    unaligned = np.frombuffer(buf, dtype=np.float64, count=128, offset=1).reshape(64, 2)
    blocks: list[tuple[str, Any]] = [
        ("empty (0, 2)", np.zeros((0, 2))),
        ("empty (0,)", np.zeros(0)),
        ("(0, 0)", np.zeros((0, 0))),
        ("(2, 0)", np.zeros((2, 0))),
        ("(0, 2, 0)", np.zeros((0, 2, 0))),
        ("32-D", np.zeros((1,) * 32)),
        ("zero strides", as_strided(np.zeros(2), shape=(1000, 2), strides=(0, 8))),
        ("all-zero strides", as_strided(np.zeros(1), shape=(1000, 2), strides=(0, 0))),
        ("negative strides", z[::-1, ::-1]),
        (
            "odd byte strides",
            as_strided(np.zeros(400, np.uint8), shape=(20, 2), strides=(17, 3)).view(np.uint8),
        ),
        (
            "int16 with odd byte stride",
            as_strided(np.zeros(400, np.int16), shape=(20, 2), strides=(7, 3)),
        ),
        ("unaligned float64", unaligned),
        ("huge values", np.full((64, 2), 1.7e308)),
        ("huge float32", np.full((64, 2), 3.4e38, np.float32)),
        ("subnormals", np.full((64, 2), 5e-324)),
        ("int16 extremes", np.full((64, 2), -32768, np.int16)),
        ("uint32 extremes", np.full((64, 2), 2**32 - 1, np.uint32)),
        ("int32 extremes", np.full((64, 2), -(2**31), np.int32)),
        ("masked", np.ma.masked_array(z, mask=z > -1)),
        ("matrix-like subclass", z.view(type("Sub", (np.ndarray,), {}))),
        ("record", np.zeros(5, dtype=[("a", "f8"), ("b", "f8")])),
        ("datetime", np.zeros((5, 2), "M8[s]")),
        ("void", np.zeros((5, 2), "V8")),
        ("bytes", b"abcdefgh"),
        ("bytearray", bytearray(16)),
        ("memoryview", memoryview(np.zeros((5, 2)))),
        ("generator", (i for i in range(3))),
        ("dict", {"a": np.zeros(3)}),
        ("set", {1.0, 2.0}),
        ("list of None", [None, None]),
        ("nested ragged", [[1.0, [2.0]], [3.0]]),
        ("list of 0-d arrays", [np.array(1.0), np.array(2.0)]),
        ("tuple of scalars", (1.0, 2.0)),
        ("list of empty arrays", [np.zeros(0), np.zeros(0)]),
        ("list of 3", [np.zeros(4)] * 3),
        ("list of huge ints", [[2**70, 1], [1, 2]]),
        ("deep nesting", [[[[[[1.0]]]]]]),
        ("list with an object", [np.zeros(3), object()]),
        ("list mixing dtypes", [np.zeros(3, np.int16), np.zeros(3, np.uint16)]),
        ("tuple with strided and negative", (z[::-2, 0], z[::2, 1])),
        (
            "an array-like that raises",
            type("Bad", (), {"__array__": lambda self, *a, **k: 1 / 0})(),
        ),
        ("a list subclass", type("L", (list,), {})([np.zeros(3), np.zeros(3)])),
        ("big-endian in list", [np.zeros(3, ">f8"), np.zeros(3, ">f8")]),
        (
            "list of zero-stride channels",
            [np.broadcast_to(1.0, (100,)), np.broadcast_to(2.0, (100,))],
        ),
        ("overlapping frames", as_strided(np.zeros(100), shape=(99, 2), strides=(8, 8))),
        ("inf in int-converted list", [[math.inf, 0.0], [0.0, 0.0]]),
    ]
    return blocks


@pytest.mark.parametrize("channels", [1, 2, 5])
@pytest.mark.parametrize("algorithm", ["iq", "goertzel"])
def test_bad_blocks_never_panic(channels: int, algorithm: str) -> None:
    # (a 2^30 window is valid too, but constructing one materialises 8 GB of weights even
    # for a rectangular Goertzel detector that keeps none: see the report; 2^20 here)
    for window_length, hop in [(2, 1), (10, 3), (10, 10), (64, 64), (2**20, 2**19)]:
        det = PhaseDetector(0.1, 1.0, window_length, hop, channels, algorithm)
        for label, x in hostile_blocks():
            before = (det.samples_seen, det.windows_emitted)
            e = call_guarded(lambda det=det, x=x: det.process(x))
            assert_no_panic(e, f"{det!r}.process({label})")
            if e is not None:
                assert (det.samples_seen, det.windows_emitted) == before, label
        for k in [0, 2**32, 2**63, 2**64 - 1]:
            assert_no_panic(
                call_guarded(lambda det=det, k=k: det.window_start(k)), f"window_start({k})"
            )
            assert_no_panic(
                call_guarded(lambda det=det, k=k: det.outputs_for(k)), f"outputs_for({k})"
            )
