"""Limits and rejected calls: outputs too large for memory raise ``MemoryError``, work is
bounded (the frame reader is linear, thread counts are capped), a rejected call leaves a
detector or pipeline where it was (also while another thread writes into the input),
every solve method refuses a dead Vm channel alike, huge finite samples are refused by
index, a constant offset leaves every window unbiased, and wrong arguments raise typed
errors that name the parameter. ``docs/reliability.md`` lists these guarantees.
"""

from __future__ import annotations

import math
import struct
import threading

import numpy as np
import pytest
from selfsense import (
    Biquad,
    Circuit,
    LowPass1,
    PhaseDetector,
    Pid,
    SolveStatus,
    Supply,
    forward,
    solve_capacitance,
)
from selfsense import board as board_mod
from selfsense.errors import (
    AllocationError,
    NonPhysicalError,
    OverflowRangeError,
    ParameterError,
    ParameterTypeError,
    ShapeError,
)
from selfsense.io import board as framing
from selfsense.pipeline import PipelineBatch, build_pipeline, records
from selfsense.reference.demod import ReferencePhaseDetector

CIRCUIT, SUPPLY = Circuit.authors_board(), Supply.authors_firmware()
F, FS, N = 1e3, 4e4, 400
WINDOWS = [
    "rect",
    "hann",
    "hamming",
    "blackman",
    "blackmanharris",
    "flattop",
    ("kaiser", 8.0),
    ("kaiser", 14.0),
]
METHODS = ["phasor", "a1_exact", "a1", "a1_printed"]


def pipeline(**kw):
    return build_pipeline(F, FS, N, circuit=CIRCUIT, supply=SUPPLY, **kw)


def volts(n: int, ca: float = 200e-12, offset: float = 0.0, phase0: float = 0.3) -> np.ndarray:
    """(Vnet, Vm) in volts for a constant Ca, each channel shifted by ``offset``."""
    vm = forward(np.array([ca]), CIRCUIT, SUPPLY, F, vnet=12.0).vm[0]
    e = np.exp(1j * (2 * np.pi * F / FS * np.arange(n) + phase0))
    return np.column_stack([(12.0 * e).real, (vm * e).real]) + offset


# --- outputs larger than memory ------------------------------------------------------


def test_a_gap_whose_records_cannot_be_stored_raises_memory_error_naming_the_bytes():
    p = pipeline()
    before = p.checkpoint()
    with pytest.raises(AllocationError, match=r"n: the records of \d+ windows need \d+ bytes"):
        p.gap(429_496_729_500)
    assert p.checkpoint() == before
    assert issubclass(AllocationError, MemoryError)


def test_detector_phasors_larger_than_memory_raise_memory_error():
    d = PhaseDetector(F, FS, 2, channels=2)
    big = np.broadcast_to(np.zeros(2), (2**36, 2))
    with pytest.raises(AllocationError, match=r"x: the phasors of \d+ windows of 2 channels need "):
        d.process(big)
    assert d.samples_seen == 0


def test_pipeline_records_larger_than_memory_raise_memory_error():
    p = pipeline()
    with pytest.raises(AllocationError, match="process the stream in blocks"):
        p.process(np.broadcast_to(np.zeros(2), (2**40, 2)))


# --- bounded work ----------------------------------------------------------------------


def _hashed_bytes(monkeypatch, data: bytes) -> tuple[int, int]:
    """Bytes the reader's CRC routine hashes for ``data`` fed in 4 kB chunks, and the
    number of CRC errors it counts."""
    count = [0]
    orig = framing._crc_hqx

    def counting(b, crc):
        count[0] += len(b)
        return orig(b, crc)

    monkeypatch.setattr(framing, "_crc_hqx", counting)
    r = framing.FrameReader()
    for i in range(0, len(data), 4096):
        assert r.feed(data[i : i + 4096]) == []
    return count[0], r.stats.crc_errors


@pytest.mark.slow
def test_frame_reader_work_is_linear_in_valid_looking_headers(monkeypatch):
    # every 12 bytes a header claiming 4096 x 8 float32 (131 kB) with a wrong CRC
    head = struct.pack("<2sBBBBIH", framing.SYNC, 1, 3, 8, 0, 7, 4096)
    one = head * (2**20 // len(head))
    w1, e1 = _hashed_bytes(monkeypatch, one)
    w4, e4 = _hashed_bytes(monkeypatch, one * 4)
    assert e1 > 70_000 and e4 > 4 * e1 - 20_000  # every candidate was checked
    assert w1 < 40 * len(one)  # a bounded amount per byte (was 131 kB per candidate)
    assert w4 / w1 < 4.6


def test_frame_reader_still_decodes_frames_split_anywhere():
    frames = [
        framing.encode_frame(s, np.arange(6, dtype=np.int16).reshape(3, 2)) for s in (1, 2, 4)
    ]
    stream = b"\x00\xa5" + frames[0] + b"\xa5\x5a\x01" + frames[1] + frames[2]
    r = framing.FrameReader()
    got = []
    for i in range(0, len(stream), 5):
        got += r.feed(stream[i : i + 5])
    assert [f.seq for f in got] == [1, 2, 4]
    assert r.stats.gaps[0].frames == 1
    np.testing.assert_array_equal(got[2].data, np.arange(6).reshape(3, 2))


@pytest.mark.parametrize("threads", [10**6, 257, 0, -1])
def test_pipeline_batch_thread_count_is_bounded(threads):
    with pytest.raises(ParameterError, match=rf"threads = {threads} is out of range") as e:
        PipelineBatch([pipeline()], threads=threads)
    assert e.value.parameter == "threads"
    if threads > 0:
        assert "requires 1 <= threads <= 256" in str(e.value)
    assert PipelineBatch([pipeline()], threads=256).threads == 256


# --- a rejected call leaves the state where it was -------------------------------------


def _race(obj, x: np.ndarray, write) -> tuple[BaseException | None, object]:
    """Run ``obj.process(x)`` while another thread calls ``write(x)`` repeatedly."""
    stop = threading.Event()

    def writer():
        while not stop.is_set():
            write(x)

    t = threading.Thread(target=writer)
    t.start()
    try:
        return None, obj.process(x)
    except (ParameterError, OverflowRangeError) as e:
        return e, None
    finally:
        stop.set()
        t.join()


@pytest.mark.parametrize("health", [None, {}])
def test_pipeline_state_survives_nan_written_into_the_input_during_the_call(health):
    rng = np.random.default_rng(5)
    x = volts(2_000_000)
    rejected = 0
    for _ in range(6):
        p = pipeline(pid={"kp": 1e9, "ki": 1e11, "kd": 0.0}, health=health)
        p.setpoint = 2e-10
        p.process(volts(4000))
        before = p.checkpoint()
        x[:] = volts(len(x))

        def write(a, rng=rng):
            i = int(rng.integers(len(a) // 2, len(a)))
            a[i, 1] = np.nan

        err, rec = _race(p, x, write)
        if err is None:
            assert np.isfinite(rec["ca"]).all() and np.isfinite(rec["command"]).all()
        else:
            rejected += 1
            assert err.parameter == "x"
            assert p.checkpoint() == before  # nothing advanced, nothing corrupted
    assert rejected >= 1


def test_detector_never_returns_nan_windows_while_the_input_is_overwritten():
    rng = np.random.default_rng(7)
    x = volts(2_000_000)
    for _ in range(6):
        d = PhaseDetector(F, FS, N, channels=2)
        x[:] = volts(len(x))

        def write(a, rng=rng):
            a[int(rng.integers(len(a) // 4, len(a))), 0] = np.inf

        err, out = _race(d, x, write)
        if err is None:
            assert np.isfinite(out.view(float)).all()
        else:
            assert err.parameter == "x"
            assert d.samples_seen == 0


# --- huge finite samples ---------------------------------------------------------------


@pytest.mark.parametrize("value", [1e305, -1e308, 1.7e308])
def test_samples_beyond_1e300_are_refused_by_index(value):
    x = volts(800)
    x[123, 1] = value
    d = PhaseDetector(F, FS, N, channels=2)
    with pytest.raises(OverflowRangeError, match=r"x: element 247 is .*\(\|x\| <= 1e300\)") as e:
        d.process(x)
    assert e.value.index == 247 and d.samples_seen == 0
    p = pipeline()
    before = p.checkpoint()
    with pytest.raises(OverflowRangeError, match="element 247"):
        p.process(x)
    assert p.checkpoint() == before
    x[123, 1] = 1e300  # the limit itself is taken, with finite phasors
    assert np.isfinite(d.process(x).view(float)).all()


# --- DC rejection ----------------------------------------------------------------------


@pytest.mark.parametrize("window", WINDOWS)
@pytest.mark.parametrize("algorithm", ["iq", "goertzel"])
def test_a_constant_offset_does_not_bias_the_detector(window, algorithm):
    x = volts(4000)
    a = PhaseDetector(F, FS, N, 150, algorithm=algorithm, window=window).process(x)
    b = PhaseDetector(F, FS, N, 150, algorithm=algorithm, window=window).process(x + 1.25)
    assert np.max(np.abs(b - a) / np.abs(a)) <= 1e-9


@pytest.mark.parametrize("window", WINDOWS)
def test_a_constant_offset_does_not_bias_the_pipeline_capacitance(window):
    # the ADC's +1.25 V level shift at the network: Kaiser(8) read -0.94 % before
    plain = pipeline(window=window).process(volts(8000))["ca"]
    shifted = pipeline(window=window).process(volts(8000, offset=1.25))["ca"]
    assert np.max(np.abs(shifted / plain - 1.0)) <= 1e-6


@pytest.mark.parametrize("window", ["rect", "hann", ("kaiser", 8.0)])
@pytest.mark.parametrize("algorithm", ["iq", "goertzel"])
def test_the_reference_detector_removes_the_offset_as_the_core_does(window, algorithm):
    x = volts(900, offset=1.25)[:, :1] * 1000.0
    core = PhaseDetector(F, FS, 410, 137, channels=1, algorithm=algorithm, window=window)
    ref = ReferencePhaseDetector(F, FS, 410, 137, channels=1, algorithm=algorithm, window=window)
    got = core.process(x)[:, 0]
    want = np.array([row[0] for row in ref.process(x)])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())


# --- the same low-signal gate for every method -----------------------------------------


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("scale", [3e-4, 1e-6, 1e-30, 1e-300])
def test_every_method_refuses_a_dead_vm_channel_with_the_same_status(method, scale):
    rng = np.random.default_rng(11)
    vm = scale * (rng.standard_normal(64) + 1j * rng.standard_normal(64))
    r = solve_capacitance(12.0 + 0j, vm, CIRCUIT, SUPPLY, F, method=method, full=True)
    ref = solve_capacitance(12.0 + 0j, vm, CIRCUIT, SUPPLY, F, method="phasor", full=True)
    np.testing.assert_array_equal(r.status, ref.status)
    assert (r.status == SolveStatus.NOT_CAPACITIVE).all()
    assert np.isnan(r.ca).all()
    with pytest.raises(NonPhysicalError, match="vm: .*not capacitive"):
        solve_capacitance(12.0 + 0j, complex(vm[0]), CIRCUIT, SUPPLY, F, method=method)


@pytest.mark.parametrize("method", ["phasor", "a1_exact", "a1"])
def test_every_method_still_solves_a_live_channel(method):
    # (the chain as printed is wrong and leaves its own domain on this board)
    vm = forward(np.array([200e-12]), CIRCUIT, SUPPLY, F, vnet=12.0).vm
    ca = solve_capacitance(12.0 + 0j, vm, CIRCUIT, SUPPLY, F, method=method)
    assert np.isfinite(ca).all() and 50e-12 < ca[0] < 400e-12


# --- typed errors naming the parameter -------------------------------------------------


def _lowpass_step(dt):
    return LowPass1(5.0, 0.01).step(1.0, dt)


def _set_integral(obj, v):
    obj.integral = v


CASES = [
    (
        "window_length=-5",
        lambda: pipeline_args(window_length=-5),
        ParameterError,
        "window_length = -5 is out of range",
    ),
    ("hop=-1", lambda: pipeline_args(hop=-1), ParameterError, "hop = -1 is out of range"),
    (
        "window_length=1.5",
        lambda: pipeline_args(window_length=1.5),
        ParameterTypeError,
        "window_length must be an integer",
    ),
    ("gap(-1)", lambda: pipeline().gap(-1), ParameterError, "n = -1 is out of range"),
    (
        "circuit=None",
        lambda: core_pipeline(circuit=None),
        ParameterTypeError,
        "circuit: expected a selfsense.Circuit, got NoneType",
    ),
    (
        "swapped",
        lambda: core_pipeline(circuit=SUPPLY, supply=CIRCUIT),
        ParameterTypeError,
        "circuit: expected a selfsense.Circuit, got Supply",
    ),
    (
        "build swapped",
        lambda: build_pipeline(F, FS, N, circuit=SUPPLY, supply=CIRCUIT),
        ParameterTypeError,
        "circuit: expected a selfsense.Circuit",
    ),
    (
        "solve supply=None",
        lambda: solve_capacitance(12.0 + 0j, 0.9 + 0j, CIRCUIT, 3.0, F),
        ParameterTypeError,
        "supply: expected a selfsense.Supply, got float",
    ),
    (
        "chain_vm wrong",
        lambda: core_pipeline(chain_vm=CIRCUIT),
        ParameterTypeError,
        "chain_vm: expected a selfsense.Chain, got Circuit",
    ),
    (
        "Pid out_min=nan",
        lambda: Pid(1.0, 0.1, 0.0, 0.01, out_min=math.nan),
        ParameterError,
        "out_min = NaN is out of range",
    ),
    (
        "Pid int_min=nan",
        lambda: Pid(1.0, 0.1, 0.0, 0.01, int_min=math.nan),
        ParameterError,
        "int_min = NaN is out of range",
    ),
    (
        "Pid complex measurement",
        lambda: Pid(1.0, 0.1, 0.0, 0.01).step(1.0, 0.5 + 1j),
        ParameterTypeError,
        "measurement: complex values are not accepted",
    ),
    (
        "Pid numpy complex setpoint",
        lambda: Pid(1.0, 0.1, 0.0, 0.01).step(np.complex128(1.0), 0.5),
        ParameterTypeError,
        "setpoint: complex values",
    ),
    (
        "Pid.run complex array",
        lambda: Pid(1.0, 0.1, 0.0, 0.01).run(1.0, np.array([0.5 + 1j, 0.2])),
        ParameterTypeError,
        "measurement: complex values",
    ),
    (
        "Pid.run complex list",
        lambda: Pid(1.0, 0.1, 0.0, 0.01).run([1.0, 2j], np.zeros(2)),
        ParameterTypeError,
        "setpoint: complex values",
    ),
    (
        "Pid.step dt=0",
        lambda: Pid(1.0, 0.1, 0.0, 0.01).step(1.0, 0.5, dt=0.0),
        ParameterError,
        "dt = 0 is out of range",
    ),
    (
        "Pid.integral=nan",
        lambda: _set_integral(Pid(1.0, 0.1, 0.0, 0.01), math.nan),
        ParameterError,
        "integral = NaN is out of range",
    ),
    (
        "Pipeline.integral=inf",
        lambda: _set_integral(pipeline(pid={"kp": 1.0, "ki": 1.0, "kd": 0.0}), math.inf),
        ParameterError,
        "integral = inf is out of range",
    ),
    ("LowPass1 dt=0", lambda: _lowpass_step(0.0), ParameterError, "dt = 0 is out of range"),
    ("LowPass1 dt=-1", lambda: _lowpass_step(-1.0), ParameterError, "dt = -1 is out of range"),
    (
        "LowPass1 dt=nan",
        lambda: _lowpass_step(math.nan),
        ParameterError,
        "dt = NaN is out of range",
    ),
    (
        "LowPass1 complex x",
        lambda: LowPass1(5.0, 0.01).step(1j),
        ParameterTypeError,
        "x: complex values",
    ),
    (
        "Biquad a of 1",
        lambda: Biquad([1.0, 0.0, 0.0], [0.1]),
        ShapeError,
        "a: expected 2 coefficients, got 1",
    ),
    (
        "Biquad b of 4",
        lambda: Biquad([1.0, 0.0, 0.0, 0.0], [0.1, 0.0]),
        ShapeError,
        "b: expected 3 coefficients, got 4",
    ),
    (
        "records wrong fields",
        lambda: records(np.zeros(3, dtype=[("a", "f8")])),
        ParameterTypeError,
        "rec: expected the structured records",
    ),
    (
        "forward vnet tuple",
        lambda: forward(np.array([1e-10]), CIRCUIT, SUPPLY, F, vnet=(1, 2)),
        ParameterTypeError,
        "vnet: expected a complex number",
    ),
    ("board load NUL", lambda: board_mod.load("a\0b.toml"), ParameterError, "path: cannot read"),
    (
        "board save NUL",
        lambda: board_mod.save(board_mod.Board.seed(), "a\0b.toml"),
        ParameterError,
        "path: .* contains a NUL byte",
    ),
]


def pipeline_args(window_length=N, hop=None):
    return build_pipeline(F, FS, window_length, hop, circuit=CIRCUIT, supply=SUPPLY)


def core_pipeline(circuit=CIRCUIT, supply=SUPPLY, **kw):
    from selfsense._core import Pipeline

    return Pipeline(F, FS, N, circuit=circuit, supply=supply, **kw)


@pytest.mark.parametrize(("label", "call", "cls", "message"), CASES, ids=[c[0] for c in CASES])
def test_wrong_arguments_raise_typed_errors_naming_the_parameter(label, call, cls, message):
    with pytest.raises(cls, match=message) as e:
        call()
    assert type(e.value) is cls or issubclass(type(e.value), cls)
    assert getattr(e.value, "parameter", None) is not None, label
