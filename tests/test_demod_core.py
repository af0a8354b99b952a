"""The Rust core (``selfsense.PhaseDetector``) against the pure-Python reference.

Tolerances (``eps`` = 2.2e-16, ``scale`` = max |x| of the channel, ``rho`` = sum|w| / sum(w),
1 for non-negative windows, about 2.6 for the flat-top window whose edge weights are
negative):

* every supported dtype converts to float64 exactly, so one rule serves all of them;
* I/Q: the core sums ``N`` products of rounded table entries (``w[n]cos``, ``w[n]sin``)
  with the samples and rotates by one rounded phasor; its error is below
  ``(N + 2) * eps * rho * 2*scale`` in the worst case, and ``~sqrt(N) eps`` typically.
  We allow ``(8N + 16) * eps * rho * scale``: at N = 48 that is 9e-14 relative, far
  below anything an indexing, phase or channel bug produces (>= 1/N of the signal);
* Goertzel: the second-order recursion amplifies rounding like ``N^2`` (measured:
  < 0.1 * N^2 * eps * scale for 1e-6 <= f/fs <= 0.499999, N <= 1024). We allow
  ``(2N^2 + 8N + 16) * eps * rho * scale``;
* the reference itself is accurate to a few ulps (exact phase, ``math.fsum``).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import selfsense
from hypothesis import assume, given, note
from hypothesis import strategies as st
from selfsense.reference.demod import ReferencePhaseDetector, window_weights

EPS = float(np.finfo(np.float64).eps)
DTYPES = ["int16", "uint16", "int32", "uint32", "float32", "float64"]
NAMED_WINDOWS = ["rect", "hann", "hamming", "blackman", "blackmanharris", "flattop"]


# ------------------------------------------------------------------------------ helpers
def tolerance(algorithm: str, n: int, weights: list[float]) -> float:
    """Allowed |core - reference| per unit of signal scale (see the module docstring)."""
    rho = math.fsum(abs(w) for w in weights) / abs(math.fsum(weights))
    if algorithm == "goertzel":
        return (2 * n * n + 8 * n + 16) * EPS * rho
    return (8 * n + 16) * EPS * rho


def channel_scale(x: np.ndarray) -> np.ndarray:
    """max |x| per channel, never 0 (an all-zero channel must then give exactly 0)."""
    if x.shape[0] == 0:
        return np.full(x.shape[1], 1e-300)
    return np.maximum(np.max(np.abs(x.astype(np.float64)), axis=0), 1e-300)


def assert_close(got: np.ndarray, want: np.ndarray, tol: np.ndarray, what: str = "") -> None:
    got = np.asarray(got)
    want = np.asarray(want, dtype=np.complex128).reshape(got.shape)
    err = np.abs(got - want)
    bad = err > tol
    if bad.any():
        k, c = np.argwhere(bad)[0]
        raise AssertionError(
            f"{what}: first mismatch at window {k}, channel {c}: core {got[k, c]!r}, "
            f"want {want[k, c]!r}, |diff| {err[k, c]:.3e} > tol {np.broadcast_to(tol, got.shape)[k, c]:.3e}; "
            f"{bad.sum()} of {bad.size} outside"
        )


def make_signal(
    rng: np.random.Generator, kind: str, dtype: str, n: int, c: int, r: float
) -> np.ndarray:
    dt = np.dtype(dtype)
    if dt.kind in "iu":
        info = np.iinfo(dt)
        lo, hi = int(info.min), int(info.max)
        if kind == "noise":
            return rng.integers(lo, hi, size=(n, c), endpoint=True, dtype=dt)
        if kind == "extreme":
            return np.where(rng.random((n, c)) < 0.5, lo, hi).astype(dt)
        if kind == "constant":
            return np.full((n, c), rng.integers(lo, hi, endpoint=True), dtype=dt)
        mid, amp = (lo + hi) / 2, (hi - lo) / 2 * 0.9
        m = np.arange(n)[:, None]
        t = mid + amp * np.cos(2 * np.pi * r * m + rng.uniform(-np.pi, np.pi, c))
        return np.clip(np.round(t + rng.normal(0, 3, (n, c))), lo, hi).astype(dt)
    scale = 10.0 ** rng.uniform(-6, 6)
    if kind == "noise":
        x = rng.standard_normal((n, c)) * scale
    elif kind == "extreme":
        big = 1e30 if dt == np.float32 else 1e300
        x = np.where(rng.random((n, c)) < 0.5, -big, big) * rng.random((n, c))
    elif kind == "constant":
        x = np.full((n, c), scale * rng.standard_normal())
    else:
        m = np.arange(n)[:, None]
        x = scale * (
            np.cos(2 * np.pi * r * m + rng.uniform(-np.pi, np.pi, c))
            + 0.01 * rng.standard_normal((n, c))
        )
    return x.astype(dt)


def as_layout(x: np.ndarray, layout: str, c: int):
    """The same frames in another memory layout the binding accepts."""
    if layout == "C":
        return np.ascontiguousarray(x)
    if layout == "F":
        return np.asfortranarray(x)
    if layout == "strided":  # every other row of a wider, taller buffer
        big = np.zeros((2 * x.shape[0], 2 * c + 1), dtype=x.dtype)
        big[::2, 1 : 2 * c + 1 : 2] = x
        v = big[::2, 1 : 2 * c + 1 : 2]
        assert not v.flags.c_contiguous or x.shape[0] <= 1
        return v
    if layout == "list":
        return [np.ascontiguousarray(x[:, i]) for i in range(c)]
    if layout == "tuple-strided":
        return tuple(x[:, i] for i in range(c))
    if layout == "1d":
        return np.ascontiguousarray(x[:, 0])
    raise ValueError(layout)


def make_window(draw, n: int):
    kind = draw(st.sampled_from(NAMED_WINDOWS + ["kaiser", "custom"]))
    if kind == "kaiser":
        return ("kaiser", draw(st.floats(0.0, 30.0)))
    if kind == "custom":
        seed = draw(st.integers(0, 2**32 - 1))
        w = np.random.default_rng(seed).uniform(0.0, 1.0, n)
        w[draw(st.integers(0, n - 1))] += 0.5  # positive sum
        return w
    return kind


@st.composite
def streams(draw, max_n: int = 48, dtypes: list[str] = DTYPES):
    """A detector configuration, a signal and a chunking of it."""
    c = draw(st.sampled_from([1, 2, 3, 4, 5]))
    n = draw(st.integers(2, max_n))
    h = draw(st.integers(1, n))
    r = draw(st.floats(0.0, 0.5, exclude_min=True, exclude_max=True))
    assume(r > 1e-12)  # below that, Goertzel's 1/sin(w) factors make the N^2 bound meaningless
    fs = draw(st.sampled_from([1.0, 8_000.0, 48_000.0, 1e6, 3.3e9]))
    f = r * fs
    assume(0.0 < f < fs / 2)
    algorithm = draw(st.sampled_from(["iq", "goertzel"]))
    window = make_window(draw, n)
    dtype = draw(st.sampled_from(dtypes))
    kind = draw(st.sampled_from(["noise", "tone", "extreme", "constant"]))
    total = draw(st.integers(0, 4 * n + 12))
    seed = draw(st.integers(0, 2**32 - 1))
    x = make_signal(np.random.default_rng(seed), kind, dtype, total, c, f / fs)
    sizes = draw(
        st.lists(st.one_of(st.just(0), st.just(1), st.integers(0, 2 * n + 2)), max_size=10)
    )
    layouts = ["C", "F", "strided", "list", "tuple-strided"] + (["1d"] if c == 1 else [])
    chunk_layouts = draw(
        st.lists(st.sampled_from(layouts), min_size=len(sizes) + 1, max_size=len(sizes) + 1)
    )
    return dict(
        f=f,
        fs=fs,
        n=n,
        h=h,
        c=c,
        algorithm=algorithm,
        window=window,
        x=x,
        sizes=sizes,
        layouts=chunk_layouts,
    )


def chunks(x: np.ndarray, sizes: list[int]):
    """Split x by the given sizes (clipped to what is left), the remainder last."""
    pos = 0
    for s in sizes:
        s = min(s, x.shape[0] - pos)
        yield x[pos : pos + s]
        pos += s
    yield x[pos:]


def detector(s: dict, cls=selfsense.PhaseDetector):
    return cls(s["f"], s["fs"], s["n"], s["h"], s["c"], s["algorithm"], s["window"])


# ------------------------------------------------------------------- core == reference
@given(streams())
def test_core_matches_reference(s: dict) -> None:
    """Random f, N, H, C, dtype, window, algorithm, signal and chunking (0- and 1-frame
    chunks, mixed layouts): the core's phasors equal the reference's within `tolerance`."""
    x = s["x"]
    det = detector(s)
    note(repr(det))
    got = []
    for part, layout in zip(chunks(x, s["sizes"]), s["layouts"], strict=True):
        expect_rows = det.outputs_for(part.shape[0])
        y = det.process(as_layout(part, layout, s["c"]))
        assert y.dtype == np.complex128 and y.shape == (expect_rows, s["c"])
        got.append(y)
    got = np.concatenate(got)
    assert det.samples_seen == x.shape[0]
    assert det.windows_emitted == got.shape[0] == max(0, (x.shape[0] - s["n"]) // s["h"] + 1)

    ref = detector(s, ReferencePhaseDetector)
    want = np.array(ref.process(x), dtype=np.complex128).reshape(-1, s["c"])
    tol = tolerance(s["algorithm"], s["n"], ref.weights) * channel_scale(x)
    assert_close(got, want, tol[None, :], repr(det))


@pytest.mark.parametrize("algorithm", ["iq", "goertzel"])
@pytest.mark.parametrize("window", ["rect", "blackmanharris", ("kaiser", 9.0)])
@pytest.mark.parametrize(
    "n, h, r", [(1000, 1000, 0.01), (2048, 300, 0.123456789), (777, 1, 0.4987)]
)
def test_core_matches_reference_long_windows(
    algorithm: str, window, n: int, h: int, r: float
) -> None:
    """Realistic window lengths (the hypothesis test keeps N small for speed)."""
    rng = np.random.default_rng(n)
    total = n + 3 * h + (5 if h > 1 else 20)
    x = rng.integers(-32768, 32767, size=(total, 2), dtype=np.int16)
    det = selfsense.PhaseDetector(r * 1e6, 1e6, n, h, 2, algorithm, window)
    got = np.concatenate([det.process(x[:101]), det.process(x[101:])])
    ref = ReferencePhaseDetector(r * 1e6, 1e6, n, h, 2, algorithm, window)
    want = np.array(ref.process(x))
    assert got.shape == want.shape and got.shape[0] >= 4
    assert_close(got, want, tolerance(algorithm, n, ref.weights) * channel_scale(x))


# -------------------------------------------------------------- chunking and layouts
@given(
    n=st.integers(2, 3000),
    hop_frac=st.floats(0.0, 1.0),
    c=st.sampled_from([1, 2, 3, 4, 7]),
    algorithm=st.sampled_from(["iq", "goertzel"]),
    window=st.sampled_from(["rect", "hann", "flattop"]),
    seed=st.integers(0, 2**32 - 1),
    sizes=st.lists(
        st.one_of(st.just(0), st.just(1), st.integers(0, 5000)), min_size=1, max_size=12
    ),
)
def test_chunked_equals_all_at_once(n, hop_frac, c, algorithm, window, seed, sizes) -> None:
    """Float64; any chunking gives the all-at-once outputs to 1e-12 relative to the signal
    scale (splitting a window only regroups the partial sums of its dot product: a few
    ulps; Goertzel's recursion runs in the same order whatever the chunking)."""
    h = max(1, min(n, round(hop_frac * n)))
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((sum(sizes) + n, c)) * 100.0
    whole = selfsense.PhaseDetector(0.0123 * 1e6, 1e6, n, h, c, algorithm, window).process(x)
    det = selfsense.PhaseDetector(0.0123 * 1e6, 1e6, n, h, c, algorithm, window)
    parts = np.concatenate([det.process(p) for p in chunks(x, sizes)])
    assert parts.shape == whole.shape
    np.testing.assert_allclose(parts, whole, rtol=0, atol=1e-12 * np.max(np.abs(x)))
    if algorithm == "goertzel":
        assert np.array_equal(parts, whole)


LAYOUT_CASES = [
    "C",
    "F",
    "strided",
    "list",
    "tuple-strided",
    "broadcast-frames",
    "broadcast-channels",
    "reversed",
    "readonly",
    "transposed-view",
    "overlapping",
    "list-broadcast",
]


@pytest.mark.parametrize("dtype", ["int16", "float64", "float32"])
@pytest.mark.parametrize("c", [1, 2, 3, 4, 6])
@pytest.mark.parametrize("layout", LAYOUT_CASES)
def test_layouts_agree(layout: str, c: int, dtype: str) -> None:
    """Every accepted memory layout of the same frames gives the C-order result
    (to 1e-12 relative: the kernels are chosen by layout, their sums are ordered alike)."""
    rng = np.random.default_rng(c)
    n_frames, n, h = 700, 64, 24
    base = make_signal(rng, "noise", dtype, n_frames, c, 0.1)
    if layout == "broadcast-frames":  # one frame repeated: frame stride 0
        x_ref = np.tile(base[:1], (n_frames, 1))
        x_in = np.broadcast_to(base[0], (n_frames, c))
    elif layout == "broadcast-channels":  # one channel repeated: channel stride 0
        x_ref = np.repeat(base[:, :1], c, axis=1)
        x_in = np.broadcast_to(base[:, :1], (n_frames, c))
    elif layout == "reversed":  # negative stride: copied by the binding
        x_ref = np.ascontiguousarray(base[::-1])
        x_in = base[::-1]
    elif layout == "overlapping":  # frame stride of one element: frame i is flat[i : i + C]
        flat = np.ascontiguousarray(base[:, 0])
        x_in = np.lib.stride_tricks.as_strided(
            flat, shape=(n_frames - c + 1, c), strides=(flat.itemsize,) * 2, writeable=False
        )
        x_ref = np.ascontiguousarray(x_in)
    elif layout == "list-broadcast":  # each channel a zero-stride 1-D array
        x_ref = np.tile(base[:1], (n_frames, 1))
        x_in = [np.broadcast_to(base[0, i], (n_frames,)) for i in range(c)]
    elif layout == "readonly":
        x_ref = base
        x_in = base.copy()
        x_in.flags.writeable = False
    elif layout == "transposed-view":  # (C, n) buffer seen as (n, C)
        x_ref = base
        x_in = np.ascontiguousarray(base.T).T
    else:
        x_ref = base
        x_in = as_layout(base, layout, c)
    want = selfsense.PhaseDetector(0.1, 1.0, n, h, c).process(np.ascontiguousarray(x_ref))
    got = selfsense.PhaseDetector(0.1, 1.0, n, h, c).process(x_in)
    assert got.shape == want.shape == ((x_ref.shape[0] - n) // h + 1, c)
    np.testing.assert_allclose(
        got, want, rtol=0, atol=1e-12 * float(np.max(np.abs(base.astype(float))))
    )


@pytest.mark.parametrize("dtype", ["int16", "float64"])
def test_unaligned_array_is_accepted(dtype: str) -> None:
    """An unaligned array (samples after an odd-length packet header, np.frombuffer with an
    offset) is a valid numpy array; the binding must read it (copying if it must) and give
    the aligned result."""
    base = make_signal(np.random.default_rng(0), "noise", dtype, 300, 2, 0.1)
    buf = bytearray(base.nbytes + 1)
    x = np.frombuffer(buf, dtype=base.dtype, count=base.size, offset=1).reshape(base.shape)
    x[...] = base
    assert not x.flags.aligned and np.array_equal(x, base)
    want = selfsense.PhaseDetector(0.1, 1.0, 64, 24, 2).process(base)
    got = selfsense.PhaseDetector(0.1, 1.0, 64, 24, 2).process(x)
    np.testing.assert_allclose(
        got, want, rtol=0, atol=1e-12 * float(np.max(np.abs(base.astype(float))))
    )


def test_one_channel_input_forms_agree() -> None:
    x = np.random.default_rng(1).standard_normal(300)
    outs = [
        selfsense.PhaseDetector(0.2, 1.0, 50, 10, 1).process(v)
        for v in (x, x[:, None], [x], (x,), np.asfortranarray(x[:, None]), x.tolist())
    ]
    for o in outs[1:]:
        np.testing.assert_allclose(o, outs[0], rtol=0, atol=1e-12 * np.max(np.abs(x)))


# ------------------------------------------------------------------- algorithm choice
@given(streams(max_n=200, dtypes=["float64", "int16"]))
def test_goertzel_equals_iq(s: dict) -> None:
    """The two algorithms agree within the Goertzel tolerance (the looser of the two)."""
    x = s["x"]
    a = selfsense.PhaseDetector(s["f"], s["fs"], s["n"], s["h"], s["c"], "iq", s["window"]).process(
        x
    )
    b = selfsense.PhaseDetector(
        s["f"], s["fs"], s["n"], s["h"], s["c"], "goertzel", s["window"]
    ).process(x)
    w = ReferencePhaseDetector(s["f"], s["fs"], s["n"], s["h"], s["c"], "iq", s["window"]).weights
    tol = (tolerance("goertzel", s["n"], w) + tolerance("iq", s["n"], w)) * channel_scale(x)
    assert_close(b, a, tol[None, :], "goertzel vs iq")


# --------------------------------------------------------------- stationary tone phase
@pytest.mark.parametrize("algorithm", ["iq", "goertzel"])
@pytest.mark.parametrize(
    "p, q, n, h, window",
    [
        (1, 100, 200, 37, "rect"),  # overlapping hop that is not a multiple of the period
        (1, 100, 1000, 1000, "rect"),
        (3, 64, 64, 5, "rect"),
        (7, 128, 256, 1, "hann"),
        (5, 96, 192, 50, "blackmanharris"),
    ],
)
def test_stationary_tone_has_the_same_phase_in_every_window(algorithm, p, q, n, h, window) -> None:
    """f/fs = p/q with N a multiple of the period q (integer cycles): every window, at any
    hop, is A*exp(j*phi) to 1e-12 relative (I/Q) or the Goertzel tolerance."""
    fs = 1e6
    f = p / q * fs
    m = np.arange(20 * n)
    a = np.array([1.5, 0.25])
    phi = np.array([0.3, -2.0])
    x = a * np.cos(2 * np.pi * ((p * m[:, None]) % q) / q + phi)  # exact phase reduction
    det = selfsense.PhaseDetector(f, fs, n, h, 2, algorithm, window)
    y = np.concatenate([det.process(x[:333]), det.process(x[333:])])
    assert y.shape[0] > 10
    w = window_weights(window, n)
    tol = (tolerance(algorithm, n, w) + 1e-12) * a
    assert_close(y, np.broadcast_to(a * np.exp(1j * phi), y.shape), tol[None, :], "stationary tone")


def test_stationary_adc_tone_is_identical_in_every_window() -> None:
    """uint16 ADC codes (mid-scale offset, quantised): the signal has period q and the rect
    window spans whole periods, so every window sees the same sum; the phasor is then the
    tone's up to quantisation (|error| <= 2 codes * 2/pi, bounded here by 2 codes)."""
    p, q, n, h = 3, 50, 500, 123
    m = np.arange(40 * n)
    a, phi = 30000.0, 1.1
    codes = np.round(32768 + a * np.cos(2 * np.pi * ((p * m) % q) / q + phi)).astype(np.uint16)
    det = selfsense.PhaseDetector(p / q * 1e6, 1e6, n, h, 1)
    y = det.process(codes)[:, 0]
    assert len(y) > 100
    assert np.max(np.abs(y - y[0])) <= 1e-9 * a  # the same phasor in every window
    assert abs(y[0] - a * np.exp(1j * phi)) <= 2.0  # quantisation error, in codes


# ---------------------------------------------------------------------- long streams
DRIFT_SAMPLES = int(float(os.environ.get("SELFSENSE_DRIFT_SAMPLES", "2e7")))


@pytest.mark.parametrize("algorithm", ["iq", "goertzel"])
@pytest.mark.parametrize(
    "p, q, n, h, chunk",
    [
        (1, 100, 1000, 1000, 1_000_000),  # f/fs = 0.01, not exact in binary
        (3, 256, 1024, 1000, 1 << 20),  # exact binary ratio; window starts cycle through all phases
    ],
)
def test_no_phase_drift_over_a_long_stream(algorithm, p, q, n, h, chunk) -> None:
    """~2e7 two-channel frames (SELFSENSE_DRIFT_SAMPLES) fed in big chunks: amplitude and
    phase of every window stay within 1e-6 relative (the requirement) and in fact within
    1e-9 (the phase reference is frac(r*s) from the absolute index; the remaining error is
    the window's own rounding). The tone is generated with exact integer phase reduction
    (p*m mod q), and each chunk is a whole number of periods, so the same chunk serves
    again and again while the detector's absolute index keeps growing."""
    fs = 1e6
    m = np.arange(chunk)
    a = np.array([2.0, 0.5])
    phi = np.array([0.9, -0.4])
    x = a * np.cos(2 * np.pi * ((p * m[:, None]) % q) / q + phi)
    det = selfsense.PhaseDetector(p / q * fs, fs, n, h, 2, algorithm)
    reps = max(1, DRIFT_SAMPLES // chunk)
    outs = [det.process(x) for _ in range(reps)]
    y = np.concatenate(outs)
    assert det.samples_seen == reps * chunk
    assert det.window_start(y.shape[0] - 1) == (y.shape[0] - 1) * h >= DRIFT_SAMPLES - chunk - n
    amp_err = np.max(np.abs(np.abs(y) / a - 1))
    ph_err = np.max(np.abs(np.angle(y * np.exp(-1j * phi))))
    assert amp_err <= 1e-6 and ph_err <= 1e-6
    assert amp_err <= 1e-9 and ph_err <= 1e-9, (amp_err, ph_err)
    # the last windows equal the first ones to rounding: no trend with the index
    np.testing.assert_allclose(y[-5:], y[:5], rtol=0, atol=1e-10 * a.max())


# ------------------------------------------------------------------- interface details
def test_outputs_for_window_start_reset_and_properties() -> None:
    det = selfsense.PhaseDetector(1000.0, 48000.0, 10, 4, 3, "goertzel", ("kaiser", 5.0))
    ref = ReferencePhaseDetector(1000.0, 48000.0, 10, 4, 3, "goertzel", ("kaiser", 5.0))
    assert (det.f, det.fs, det.window_length, det.hop, det.channels, det.algorithm) == (
        1000.0,
        48000.0,
        10,
        4,
        3,
        "goertzel",
    )
    x = np.random.default_rng(3).standard_normal((50, 3))
    for a, b in [(0, 0), (0, 9), (9, 10), (10, 10), (10, 13), (13, 14), (14, 50)]:
        assert det.outputs_for(b - a) == ref.outputs_for(b - a)
        assert det.process(x[a:b]).shape[0] == len(ref.process(x[a:b]))
        assert det.samples_seen == ref.samples_seen == b
        assert det.windows_emitted == ref.windows_emitted
    for k in [0, 1, 7, 10**12]:
        assert det.window_start(k) == ref.window_start(k) == 4 * k
    first = selfsense.PhaseDetector(1000.0, 48000.0, 10, 4, 3, "goertzel", ("kaiser", 5.0)).process(
        x
    )
    det.reset()
    assert det.samples_seen == 0 and det.windows_emitted == 0
    assert np.array_equal(det.process(x), first)  # after reset the stream restarts at sample 0
    assert selfsense.PhaseDetector(1.0, 10.0, 4).channels == 2  # documented default


def test_window_start_does_not_overflow() -> None:
    """window_start(k) = k*hop exactly, or an error; never a silently wrapped u64."""
    det = selfsense.PhaseDetector(1.0, 10.0, 10, 3, 1)
    k = 2**64 - 1
    try:
        got = det.window_start(k)
    except (ValueError, OverflowError):
        return
    assert got == 3 * k


def test_outputs_for_does_not_overflow() -> None:
    """outputs_for(n) after some samples: exact, or an error; never a wrapped count."""
    det = selfsense.PhaseDetector(1.0, 10.0, 10, 3, 1)
    det.process(np.zeros(5))
    n = 2**64 - 1
    try:
        got = det.outputs_for(n)
    except (ValueError, OverflowError):
        return
    assert got == (5 + n - 10) // 3 + 1
