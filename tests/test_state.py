"""Checkpoints: every streaming object's state is saved and restored, so a
stream split anywhere and resumed in a new object (or a new process) gives outputs
bit-identical to the uninterrupted run; damaged or mismatched state is refused with a
clear error and changes nothing.

"Uninterrupted" means the same object fed the same calls: a window fed in two pieces is
summed in another order than in one, which moves results by rounding only (checked here to
1e-12 relative against a single call), so bit-identity is judged at equal call boundaries.
"""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import selfsense
from hypothesis import given
from hypothesis import strategies as st
from selfsense import (
    Biquad,
    CalibrationMap,
    Circuit,
    LowPass1,
    PhaseDetector,
    Pid,
    SelfsenseError,
    Supply,
    forward,
)
from selfsense._core import STATE_VERSION
from selfsense.pipeline import PipelineBatch, build_pipeline

PROTOCOLS = list(range(2, pickle.HIGHEST_PROTOCOL + 1))
FS, F, N = 1e6, 1e4, 1000
CIRCUIT, SUPPLY = Circuit.authors_board(), Supply.authors_firmware()


def signal(
    n: int, seed: int = 0, dtype: str = "float64", tones: tuple[float, ...] = ()
) -> np.ndarray:
    """Two channels (Vnet, Vm) of a 200 pF actuator from the exact forward model at 10 kHz
    and each extra tone (6 V each), plus noise; int16 as 1 mV codes."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    x = rng.normal(0, 0.005, (n, 2))
    for f, a in [(F, 12.0)] + [(ft, 6.0) for ft in tones]:
        vm = forward(np.array([200e-12]), CIRCUIT, SUPPLY, f, a).vm[0]
        e = np.exp(2j * np.pi * f * t / FS)
        x += np.stack([a * e.real, (vm * e).real], axis=1)
    if dtype == "int16":
        return np.round(x * 1000).astype(np.int16)
    return x


def pipeline(hop: int = N, tones: tuple[float, ...] = (), health=None):
    p = build_pipeline(
        F,
        FS,
        N,
        hop,
        circuit=CIRCUIT,
        supply=SUPPLY,
        calibration=CalibrationMap.polynomial([0.0, 1e8]),
        filter_cutoff=50.0,
        pid=dict(kp=4.5e4, ki=9e5, kd=1e3, out_min=0, out_max=6000, slew=2e5),
        window="hann",
        extra_tones=tones,
        health=health,
    )
    p.setpoint = 0.016
    return p


def feed(obj, x: np.ndarray, cuts: list[int]) -> list[np.ndarray]:
    bounds = [0, *cuts, len(x)]
    return [obj.process(x[a:b]) for a, b in zip(bounds, bounds[1:], strict=False)]


def same(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit-identical (NaN where NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


cuts_st = st.lists(st.integers(0, 6000), min_size=1, max_size=4).map(sorted)


@given(
    cuts=cuts_st,
    resume_at=st.integers(0, 3),
    protocol=st.sampled_from(PROTOCOLS),
    algorithm=st.sampled_from(["iq", "goertzel"]),
    window=st.sampled_from(["rect", "hann", ("kaiser", 6.0)]),
    hop=st.sampled_from([1000, 250, 333]),
    dtype=st.sampled_from(["float64", "int16"]),
)
def test_detector_resumes_bit_identically(cuts, resume_at, protocol, algorithm, window, hop, dtype):
    x = signal(6000, 1, dtype)
    mk = lambda: PhaseDetector(F, FS, N, hop, 2, algorithm, window)  # noqa: E731
    want = np.concatenate(feed(mk(), x, cuts))
    k = min(resume_at, len(cuts))  # resume after the k-th cut
    bounds = [0, *cuts, len(x)]
    a = mk()
    got = [a.process(x[p:q]) for p, q in zip(bounds[: k + 1], bounds[1 : k + 1], strict=False)]
    b = pickle.loads(pickle.dumps(a, protocol=protocol))  # a new object from the saved state
    assert b.samples_seen == a.samples_seen == bounds[k]
    got += [b.process(x[p:q]) for p, q in zip(bounds[k:], bounds[k + 1 :], strict=False)]
    assert same(np.concatenate(got), want)
    # and against one call over the whole stream: rounding only
    whole = mk().process(x)
    assert np.max(np.abs(np.concatenate(got) - whole)) <= 1e-12 * np.max(np.abs(whole))


@given(
    cuts=cuts_st,
    resume_at=st.integers(0, 3),
    hop=st.sampled_from([1000, 400]),
    tones=st.sampled_from([(), (23e3,)]),
)
def test_pipeline_resumes_bit_identically(cuts, resume_at, hop, tones):
    x = signal(6000, 2, "int16", tones)
    want = np.concatenate(feed(pipeline(hop, tones), x, cuts))
    k = min(resume_at, len(cuts))
    bounds = [0, *cuts, len(x)]
    a = pipeline(hop, tones)
    got = [a.process(x[p:q]) for p, q in zip(bounds[: k + 1], bounds[1 : k + 1], strict=False)]
    b = pipeline(hop, tones)
    b.setpoint = 0.0  # overwritten by the restore
    b.restore(a.checkpoint())
    got += [b.process(x[p:q]) for p, q in zip(bounds[k:], bounds[k + 1 :], strict=False)]
    got = np.concatenate(got)
    assert len(got) == len(want) > 3 and same(got, want)
    assert b.samples_seen == len(x) and b.setpoint == 0.016
    assert np.all(np.isfinite(got["ca"])) and np.all(np.abs(got["ca"] / 200e-12 - 1) < 0.02)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_pipeline_pickles_with_its_configuration_and_state(protocol):
    x = signal(5000, 3, "int16")
    a = pipeline(500)
    first = a.process(x[:2222])
    b = pickle.loads(pickle.dumps(a, protocol=protocol))
    c = copy.deepcopy(a)
    ra, rb, rc = a.process(x[2222:]), b.process(x[2222:]), c.process(x[2222:])
    assert len(first) and same(ra, rb) and same(ra, rc)
    assert b.command == a.command and b.integral == a.integral


@pytest.mark.parametrize("protocol", [2, pickle.HIGHEST_PROTOCOL])
def test_health_monitor_state_is_checkpointed(protocol):
    # the monitor's history (baselines, fault clearing counters, safe state) travels with
    # the checkpoint and the pickle: a resumed pipeline raises the same fault words
    from selfsense.health import HealthConfig

    x = signal(9000, 4, "int16")
    x[5000:5400, 1] = x[5000, 1]  # a stuck Vm channel in the middle
    cfg = HealthConfig(clear_windows=3)
    want = np.concatenate(feed(pipeline(500, health=cfg), x, [5200]))  # same call boundaries
    assert np.any(want["faults"] != 0)  # the fault column fired
    a = pipeline(500, health=cfg)
    got = [a.process(x[:5200])]
    b = pipeline(500, health=cfg)
    b.restore(a.checkpoint())
    c = pickle.loads(pickle.dumps(a, protocol=protocol))
    rb, rc = b.process(x[5200:]), c.process(x[5200:])
    assert same(np.concatenate(got + [rb]), want) and same(rb, rc)
    # and a pipeline without the monitor (or with other thresholds) refuses the checkpoint
    with pytest.raises(SelfsenseError, match="configuration|health"):
        pipeline(500).restore(a.checkpoint())
    with pytest.raises(SelfsenseError, match="configuration"):
        pipeline(500, health=HealthConfig(clear_windows=4)).restore(a.checkpoint())


def test_a_new_process_resumes_the_stream(tmp_path):
    """checkpoint → pickle file → a separate Python process unpickles, continues and writes
    its records → identical to this process continuing."""
    x = signal(8000, 4, "int16")
    a = pipeline(250)
    a.process(x[:3333])
    (tmp_path / "pipe.pkl").write_bytes(pickle.dumps(a))
    np.save(tmp_path / "rest.npy", x[3333:])
    code = textwrap.dedent(f"""
        import pickle, numpy as np
        p = pickle.loads(open({str(tmp_path / "pipe.pkl")!r}, 'rb').read())
        rest = np.load({str(tmp_path / "rest.npy")!r})
        np.save({str(tmp_path / "out.npy")!r}, np.concatenate([p.process(rest[:1001]), p.process(rest[1001:])]))
    """)
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    here = np.concatenate([a.process(x[3333:4334]), a.process(x[4334:])])
    assert len(here) > 10 and same(np.load(tmp_path / "out.npy"), here)


@given(split=st.integers(0, 300), protocol=st.sampled_from(PROTOCOLS))
def test_controllers_and_filters_resume_bit_identically(split, protocol):
    y = np.sin(np.arange(300) * 0.07) * 0.6
    objs = [
        lambda: Pid(0.8, 5.0, 0.01, 0.01, tf=0.003, out_min=-1, out_max=1, slew=40.0),
        lambda: LowPass1(5.0, 0.01),
        lambda: Biquad.lowpass(3.0, 0.7, 100.0),
    ]
    for mk in objs:
        step = (lambda o, v: o.step(0.3, v)) if isinstance(mk(), Pid) else (lambda o, v: o.step(v))
        u = mk()
        want = [step(u, v) for v in y]
        a = mk()
        got = [step(a, v) for v in y[:split]]
        b = pickle.loads(pickle.dumps(a, protocol=protocol))
        got += [step(b, v) for v in y[split:]]
        assert np.asarray(got).tobytes() == np.asarray(want).tobytes()


def test_pid_state_includes_manual_mode_and_block_runs():
    a = Pid(1.0, 2.0, 0.0, 0.01)
    a.run(0.5, np.linspace(0, 0.4, 50))
    a.set_manual(0.25)
    b = Pid(1.0, 2.0, 0.0, 0.01)
    b.restore(a.checkpoint())
    assert b.manual and b.integral == a.integral and b.terms == a.terms
    b.set_auto()
    a.set_auto()
    assert b.step(0.5, 0.1) == a.step(0.5, 0.1)


def test_batch_checkpoint_and_pickle():
    x = np.stack([signal(4000, s, "int16") for s in (5, 6)])
    pipes = [pipeline(), pipeline()]
    batch = PipelineBatch(pipes, threads=2)
    c = np.ascontiguousarray
    batch.process(c(x[:, :1500]))
    states = batch.checkpoint()
    assert len(states) == 2 and all(isinstance(s, bytes) for s in states)
    other = PipelineBatch([pipeline(), pipeline()], threads=1)
    other.restore(states)
    pickled = pickle.loads(pickle.dumps(batch))
    single = pipeline()
    single.restore(states[1])  # each is a Pipeline checkpoint
    rest = c(x[:, 1500:])
    ra, rb, rc = batch.process(rest), other.process(rest), pickled.process(rest)
    assert same(ra, rb) and same(ra, rc) and same(ra[1], single.process(x[1, 1500:]))
    with pytest.raises(SelfsenseError, match=r"actuator 1.*another configuration"):
        other.restore([states[0], pipeline(500).checkpoint()])
    with pytest.raises(ValueError, match="2 checkpoints for 2|3 checkpoints for 2"):
        other.restore(states + states[:1])


# ---- refusals -----------------------------------------------------------------------


def fnv1a(b: bytes) -> int:
    h = 0xCBF29CE484222325
    for x in b:
        h = ((h ^ x) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def resign(b: bytearray) -> bytes:
    """Recompute the checksum of a hand-edited checkpoint (to reach the checks behind it)."""
    b[-8:] = fnv1a(bytes(b[:-8])).to_bytes(8, "little")
    return bytes(b)


def test_format_header():
    b = PhaseDetector(F, FS, N).checkpoint()
    assert b[:4] == b"SSCK" and int.from_bytes(b[4:6], "little") == STATE_VERSION == 1
    assert fnv1a(b[:-8]) == int.from_bytes(b[-8:], "little")


@given(i=st.integers(0, 10_000), bit=st.integers(0, 7))
def test_any_damaged_byte_is_refused_and_changes_nothing(i, bit):
    x = signal(3000, 7, "int16")
    a = pipeline(400)
    a.process(x[:1700])
    good = a.checkpoint()
    bad = bytearray(good)
    bad[i % len(bad)] ^= 1 << bit
    b = pipeline(400)
    b.process(x[:100])
    before = b.checkpoint()
    with pytest.raises(
        SelfsenseError,
        match=r"Pipeline\.restore: state: cannot restore this checkpoint: (corrupted|not a selfsense checkpoint)",
    ):
        b.restore(bytes(bad))
    assert b.checkpoint() == before


@pytest.mark.parametrize("n", [0, 5, 15, 16, 100, -1])
def test_truncated_checkpoint_is_refused(n):
    good = pipeline().checkpoint()
    with pytest.raises(SelfsenseError, match="cannot restore this checkpoint"):
        pipeline().restore(good[:n])


def test_wrong_version_kind_and_type_are_refused_by_name():
    good = bytearray(PhaseDetector(F, FS, N).checkpoint())
    v2 = bytearray(good)
    v2[4] = STATE_VERSION + 1
    with pytest.raises(SelfsenseError, match="format version not readable"):
        PhaseDetector(F, FS, N).restore(resign(v2))
    with pytest.raises(SelfsenseError, match=r"Pid\.restore: .*another kind of object"):
        Pid(1, 0, 0, 0.01).restore(bytes(good))
    with pytest.raises(SelfsenseError, match="another kind of object"):
        pipeline().restore(bytes(good))
    with pytest.raises(SelfsenseError, match="not a selfsense checkpoint"):
        PhaseDetector(F, FS, N).restore(b"\x00" * 64)
    with pytest.raises(TypeError, match=r"PhaseDetector\.restore: state must be bytes"):
        PhaseDetector(F, FS, N).restore("SSCK")
    # bytearray and memoryview are accepted
    PhaseDetector(F, FS, N).restore(bytearray(good))
    PhaseDetector(F, FS, N).restore(memoryview(bytes(good)))


@pytest.mark.parametrize(
    "change",
    [
        dict(hop=500),
        dict(f=F * (1 + 1e-12)),
        dict(window="hamming"),
        dict(algorithm="goertzel"),
        dict(channels=3),
    ],
)
def test_a_differently_configured_detector_refuses(change):
    base = dict(f=F, fs=FS, window_length=N, hop=250, channels=2, algorithm="iq", window="hann")
    a = PhaseDetector(**base)
    a.process(signal(1234))
    b = PhaseDetector(**{**base, **change})
    with pytest.raises(SelfsenseError, match="PhaseDetector with another configuration"):
        b.restore(a.checkpoint())
    assert b.samples_seen == 0


def test_custom_window_weights_are_part_of_the_configuration():
    w = np.hanning(N)
    a = PhaseDetector(F, FS, N, window=w)
    a.process(signal(1500))
    w2 = w.copy()
    w2[10] *= 1.0 + 1e-15
    with pytest.raises(SelfsenseError, match="another configuration"):
        PhaseDetector(F, FS, N, window=w2).restore(a.checkpoint())
    b = pickle.loads(pickle.dumps(a))
    assert b.window == "custom" and same(b.process(signal(700)), a.process(signal(700)))


@pytest.mark.parametrize(
    "change",
    [
        dict(filter_cutoff=40.0),
        dict(pid=dict(kp=4.4e4, ki=9e5, kd=1e3, out_min=0, out_max=6000, slew=2e5)),
        dict(calibration=CalibrationMap.polynomial([0.0, 1.01e8])),
        dict(circuit=Circuit(rm=31.0e3, ct=220e-12, rs=1.0)),
        dict(method="a1_exact"),
        dict(window="rect"),
        dict(pid=None),
        dict(filter_cutoff=None),
    ],
)
def test_a_differently_configured_pipeline_refuses_and_changes_nothing(change):
    kw = dict(
        circuit=CIRCUIT,
        supply=SUPPLY,
        calibration=CalibrationMap.polynomial([0.0, 1e8]),
        filter_cutoff=50.0,
        pid=dict(kp=4.5e4, ki=9e5, kd=1e3, out_min=0, out_max=6000, slew=2e5),
        window="hann",
    )
    a = build_pipeline(F, FS, N, **kw)
    a.process(signal(2500, dtype="int16"))
    b = build_pipeline(F, FS, N, **{**kw, **change})
    b.process(signal(1200, 9, "int16"))
    before = b.checkpoint()
    with pytest.raises(SelfsenseError, match="Pipeline with another configuration"):
        b.restore(a.checkpoint())
    assert b.checkpoint() == before


def test_checkpoint_errors_are_selfsense_errors_and_value_errors():
    with pytest.raises(ValueError):
        LowPass1(5.0, 0.01).restore(LowPass1(5.0, 0.02).checkpoint())
    with pytest.raises(selfsense.SelfsenseError, match="Biquad with other coefficients"):
        Biquad.lowpass(3.0, 0.7, 100.0).restore(Biquad.lowpass(3.1, 0.7, 100.0).checkpoint())
