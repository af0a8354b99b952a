"""The fused pipeline gives the same numbers as composing the separate pieces."""

from __future__ import annotations

import numpy as np
import pytest
from selfsense import (
    Circuit,
    LowPass1,
    PhaseDetector,
    Pid,
    SelfsenseError,
    Supply,
    forward,
    solve_capacitance,
)
from selfsense._core import CalibrationMap
from selfsense.pipeline import FIELDS, RECORD_DTYPE, PipelineBatch, build_pipeline, records

FS, F, N = 1e6, 1e4, 1000
CIRCUIT = Circuit(rm=31.1e3, ct=220e-12, rs=1.0)
SUPPLY = Supply(rps=70.7, rpp=6.4e9, cf=3000e-12)
PID = dict(kp=0.045, ki=0.9, kd=0.001, out_min=0.0, out_max=1.2)
CAL = CalibrationMap.polynomial([0.0, 1e8], 0.0, 1.0)  # 200 pF -> 20 mm


def stream(ca_per_window, quantise=True):
    """Two-channel samples whose Vm follows the exact forward model window by window."""
    vm = forward(np.asarray(ca_per_window), CIRCUIT, SUPPLY, F, 12.0).vm
    n = np.arange(len(ca_per_window) * N)
    e = np.exp(2j * np.pi * F * n / FS)
    x = np.stack([12.0 * e.real, (np.repeat(vm, N) * e).real], axis=1)
    if quantise:
        return np.round(x * 1000).astype(np.int16)  # 1 mV codes
    return x


def make(**kw):
    args = dict(circuit=CIRCUIT, supply=SUPPLY, calibration=CAL, filter_cutoff=5.0, pid=PID)
    args.update(kw)
    return build_pipeline(F, FS, N, **args)


def test_pipeline_equals_the_composed_pieces():
    ca = 200e-12 + 60e-12 * np.sin(np.arange(40) / 4)
    x = stream(ca)
    p = make()
    p.setpoint = 0.02
    r = records(p.process(x))
    # the same computation, piece by piece
    ph = PhaseDetector(F, FS, N).process(x) / 1000.0  # codes -> volts
    sol = solve_capacitance(ph[:, 0], ph[:, 1], CIRCUIT, SUPPLY, F)
    xs = CAL(np.asarray(sol, dtype=float))
    lp = LowPass1(5.0, N / FS)
    pid = Pid(0.045, 0.9, 0.001, N / FS, out_min=0.0, out_max=1.2)
    u = []
    for v in xs:
        u.append(pid.step(0.02, lp.step(v)))
    # the pipeline works in codes (no chain given): Ca is scale-free, so it agrees exactly
    np.testing.assert_allclose(r["ca"], sol, rtol=1e-12)
    np.testing.assert_allclose(r["x"], xs, rtol=1e-12)
    np.testing.assert_allclose(r["command"], u, rtol=1e-9, atol=1e-15)
    assert np.all(r["solve_status"] == 0)
    # and Ca itself is right to the quantisation of the 1 mV codes
    np.testing.assert_allclose(r["ca"], ca, rtol=2e-4)


@pytest.mark.parametrize("sizes", [[1000], [1, 999, 1000], [333], [7, 0, 1500, 1]])
def test_any_chunking_gives_the_same_records(sizes):
    x = stream(200e-12 + 30e-12 * np.cos(np.arange(12)))
    whole = make().process(x)
    p = make()
    parts, i, k = [], 0, 0
    while i < len(x):
        s = sizes[k % len(sizes)]
        parts.append(p.process(x[i : i + s]))
        i += s
        k += 1
    got = np.concatenate(parts)
    assert got.shape == whole.shape == (12,) and got.dtype.names == FIELDS
    # Chunk boundaries change only the summation order inside the detector (1e-16
    # relative). Rs = Re(Zt) is ~1 ohm out of |Zt| ~ 1 Mohm, so it moves by ~1e-10 ohm.
    # Phasor components are compared relative to the phasor's size (a component near 0
    # has no relative accuracy of its own).
    phasor = ("vnet", "vm")
    scale = max(np.abs(whole[k]).max() for k in phasor)
    for k in FIELDS:
        if k in phasor:
            np.testing.assert_allclose(got[k], whole[k], rtol=0, atol=1e-12 * scale)
        elif k == "rs":
            np.testing.assert_allclose(got[k], whole[k], rtol=0, atol=1e-6)
        else:
            np.testing.assert_allclose(got[k], whole[k], rtol=1e-12, atol=1e-300)


def test_batch_equals_each_alone_and_uses_threads():
    cas = np.linspace(100e-12, 400e-12, 8)
    xs = np.stack([stream(np.full(6, c)) for c in cas])
    pipes = [make() for _ in cas]
    for p, c in zip(pipes, cas, strict=True):
        p.setpoint = float(CAL(c)) * 0.9
    alone = np.stack([p.process(x) for p, x in zip([make() for _ in cas], xs, strict=True)])
    batch = PipelineBatch([make() for _ in cas], threads=2)
    batch.set_setpoints([float(CAL(c)) * 0.9 for c in cas])
    got = batch.process(xs)
    assert (
        got.shape == (8, 6) and got.dtype == RECORD_DTYPE and batch.threads == 2 and len(batch) == 8
    )
    rec = records(got)
    np.testing.assert_allclose(rec["ca"][:, -1], cas, rtol=2e-4)
    # same Ca as each pipeline alone (setpoints only change the command)
    np.testing.assert_array_equal(records(alone)["ca"], rec["ca"])
    ref = np.stack([p.process(x) for p, x in zip(pipes, xs, strict=True)])
    np.testing.assert_array_equal(ref, got)


def test_failed_windows_hold_the_command():
    p = make()
    p.setpoint = 0.02
    p.process(stream(np.full(3, 200e-12)))
    held = p.command
    r = records(p.process(np.zeros((2000, 2), np.int16)))
    assert np.all(np.isnan(r["ca"])) and np.all(r["command"] == held)
    assert np.all(r["solve_status"] == 2)  # NO_SIGNAL
    assert np.all(r["pid_flags"] & 8)  # NAN_HOLD


def test_configuration_errors_are_named():
    with pytest.raises(SelfsenseError, match="cutoff"):
        make(filter_cutoff=-1.0)
    with pytest.raises(ValueError, match='pid needs "kp"'):
        make(pid=dict(ki=1.0, kd=0.0))
    with pytest.raises(ValueError, match='unknown parameter "kq"'):
        make(pid=dict(kp=1.0, ki=1.0, kd=0.0, kq=2))
    with pytest.raises(ValueError, match="method must be"):
        make(method="magic")
    with pytest.raises(SelfsenseError, match="f = 600000"):
        build_pipeline(6e5, FS, N, circuit=CIRCUIT, supply=SUPPLY)
    p = make()
    with pytest.raises(SelfsenseError, match="channels"):
        p.process(np.zeros((10, 3), np.int16))
    with pytest.raises(ValueError, match="threads = 0"):
        PipelineBatch([p], threads=0)


def test_core_equals_the_pure_python_reference_pipeline():
    from selfsense.reference.pipeline import ReferencePipeline

    x = stream(200e-12 + 40e-12 * np.sin(np.arange(5)), quantise=False)
    p = make()
    p.setpoint = 0.02
    r = records(p.process(x))
    ref = ReferencePipeline(
        F, FS, N, (31.1e3, 220e-12, 1.0, np.inf), (70.7, 6.4e9, 3000e-12), [0.0, 1e8], 5.0, PID
    )
    ref.setpoint = 0.02
    got = ref.process(x)
    np.testing.assert_allclose(r["ca"], [g[0] for g in got], rtol=1e-10)
    np.testing.assert_allclose(r["command"], [g[1] for g in got], rtol=1e-8, atol=1e-15)


def test_chains_are_de_embedded_before_the_solve():

    from selfsense.chain import Chain

    chain_vm = Chain.seed_board()  # INA, 10:1, 10 kHz Butterworth (8 degrees at 1 kHz), ADC
    chain_vnet = chain_vm.replace(cutoff=np.inf)  # same scale, no low-pass
    fs, f, n = 40e3, 1e3, 400
    ca = np.full(8, 250e-12)
    vm = forward(ca, CIRCUIT, SUPPLY, f, 12.0).vm
    z_vnet, z_vm = chain_vnet.codes_phasor(12.0, f), chain_vm.codes_phasor(vm, f)
    t = np.arange(len(ca) * n)
    e = np.exp(2j * np.pi * f * t / fs)
    x = np.stack([(z_vnet * e).real, (np.repeat(z_vm, n) * e).real], axis=1)
    with_chain = build_pipeline(
        f, fs, n, circuit=CIRCUIT, supply=SUPPLY, chain_vnet=chain_vnet, chain_vm=chain_vm
    )
    np.testing.assert_allclose(records(with_chain.process(x))["ca"], ca, rtol=1e-9)
    # the same codes without de-embedding: the low-pass's 8 degrees and 1 % bias Ca
    bare = build_pipeline(f, fs, n, circuit=CIRCUIT, supply=SUPPLY)
    assert np.all(np.abs(records(bare.process(x))["ca"] / ca - 1) > 0.05)


def test_multi_tone_pipeline_tracks_breakdown():
    """Three tones; the dielectric's parallel resistance collapses half way: the fused
    pipeline's joint fit follows Rp while Ca stays put."""
    fs, n, tones = 40e3, 400, (1e3, 3.1e3, 7.3e3)
    rp = np.r_[np.full(6, 1e12), np.full(6, 1e6)]
    t = np.arange(len(rp) * n)
    vm = np.zeros(len(t))
    vnet = np.zeros(len(t))
    for f in tones:
        e = np.exp(2j * np.pi * f * t / fs)
        z = np.concatenate(
            [
                forward(
                    np.array([300e-12]),
                    Circuit(rm=31.1e3, ct=220e-12, rs=2e3, rp=r),
                    SUPPLY,
                    f,
                    4.0,
                ).vm.repeat(n)
                for r in rp
            ]
        )
        vnet += (4.0 * e).real
        vm += (z * e).real
    p = build_pipeline(tones[0], fs, n, circuit=CIRCUIT, supply=SUPPLY, extra_tones=tones[1:])
    assert p.tones == 3
    r = records(p.process(np.stack([vnet, vm], 1)))
    np.testing.assert_allclose(r["ca"], 300e-12, rtol=1e-6)
    np.testing.assert_allclose(r["rs"], 2e3, rtol=1e-4)
    assert np.all(r["rp"][:6] > 1e9)
    np.testing.assert_allclose(r["rp"][6:], 1e6, rtol=1e-4)
    with pytest.raises(SelfsenseError, match="method"):
        build_pipeline(
            1e3, fs, n, circuit=CIRCUIT, supply=SUPPLY, method="a1_exact", extra_tones=[3e3]
        )


def test_multi_tone_records_give_rs_only_where_the_window_determines_it():
    """A 1 ohm electrode beside a 300 pF transducer's 73-530 kilo-ohms: under 0.3 V of
    noise on 4 V tones (Ca to about 5 %) the joint fit cannot tell Rs from 0 within 1 %
    of the impedance, so the records' rs is NaN while the window's Ca keeps its OK
    status; noise-free, the same windows give rs."""
    fs, n, tones = 40e3, 400, (1e3, 3.1e3, 7.3e3)
    windows = 40
    t = np.arange(windows * n)
    c = Circuit(rm=31.1e3, ct=220e-12, rs=1.0)
    vm = np.zeros(len(t))
    vnet = np.zeros(len(t))
    for f in tones:
        e = np.exp(2j * np.pi * f * t / fs)
        vnet += (4.0 * e).real
        vm += (forward(300e-12, c, SUPPLY, f, 4.0).vm * e).real
    for noise, determined in ((0.0, True), (0.3, False)):
        rng = np.random.default_rng(7)
        x = np.stack([vnet, vm + noise * rng.standard_normal(len(t))], 1)
        p = build_pipeline(tones[0], fs, n, circuit=CIRCUIT, supply=SUPPLY, extra_tones=tones[1:])
        r = records(p.process(x))
        assert np.all(r["solve_status"] == 0)
        np.testing.assert_allclose(r["ca"], 300e-12, rtol=0.2)
        if determined:
            np.testing.assert_allclose(r["rs"], 1.0, atol=1e-3)
        else:
            assert np.mean(np.isnan(r["rs"])) > 0.95


def test_calibration_overflow_is_flagged_not_a_silent_nan():
    # y = c2·(Ca / 1 pF)²: finite up to Ca = 200 pF, beyond f64's range above it
    c2 = np.finfo(float).max / 200.0**2
    huge = CalibrationMap.polynomial([0.0, 0.0, c2], 0.0, 1e-12)
    ca = np.array([150e-12, 250e-12, 150e-12, 300e-12, 180e-12])
    x = stream(ca, quantise=False)
    r = records(make(calibration=huge, pid=None, filter_cutoff=None).process(x))
    assert np.all(r["solve_status"] == 0)
    np.testing.assert_array_equal(r["calibration_overflow"], [False, True, False, True, False])
    assert np.all(np.isnan(r["x"][[1, 3]]))
    np.testing.assert_allclose(
        r["x"][[0, 2, 4]], c2 * (r["ca"][[0, 2, 4]] / 1e-12) ** 2, rtol=1e-12
    )
    # an ordinary map never raises the flag
    r = records(make(pid=None).process(x))
    assert not r["calibration_overflow"].any()


def test_records_are_a_structured_array_numpy_and_pandas_take_as_is(tmp_path):
    p = make()
    p.setpoint = 0.02
    rec = p.process(stream(200e-12 + 20e-12 * np.cos(np.arange(8))))
    assert isinstance(rec, np.ndarray) and rec.shape == (8,) and rec.dtype == RECORD_DTYPE
    assert rec.dtype.names == FIELDS == tuple(p.FIELDS)
    kinds = {k: rec.dtype[k] for k in FIELDS}
    assert kinds["vnet"] == kinds["vm"] == np.complex128
    assert all(kinds[k] == np.float64 for k in ("ca", "rs", "rp", "x", "command", "setpoint"))
    assert kinds["solve_status"] == kinds["pid_flags"] == np.uint8
    assert kinds["calibration_overflow"] == np.bool_ and kinds["faults"] == np.uint16
    # fields by name, with or without records()
    np.testing.assert_allclose(rec["ca"], 200e-12 + 20e-12 * np.cos(np.arange(8)), rtol=2e-4)
    r = records(rec)
    assert list(r) == list(FIELDS) and all(np.array_equal(r[k], rec[k]) for k in ("ca", "x"))
    assert np.all(rec["setpoint"] == 0.02) and np.all(rec["solve_status"] == 0)
    # the last record is one element of the same dtype
    assert p.last.dtype == RECORD_DTYPE and p.last["ca"] == rec["ca"][-1]
    # bytes are determined by the fields (no padding): np.save round-trips bit for bit
    np.save(tmp_path / "rec.npy", rec)
    back = np.load(tmp_path / "rec.npy")
    assert back.dtype == rec.dtype and back.tobytes() == rec.tobytes()
    joined = np.concatenate([rec[:3], rec[3:]])
    assert joined.tobytes() == rec.tobytes()


def test_pandas_takes_the_records_as_they_are():
    pd = pytest.importorskip("pandas")
    rec = make().process(stream(np.full(3, 200e-12)))
    df = pd.DataFrame(rec)
    assert list(df.columns) == list(FIELDS) and np.array_equal(df["ca"].to_numpy(), rec["ca"])


def test_records_refuses_a_plain_matrix():
    from selfsense.errors import ParameterTypeError

    with pytest.raises(ParameterTypeError, match="structured records") as info:
        records(np.zeros((3, 13)))
    assert info.value.parameter == "rec"
