"""Streaming, inputs, supplies, noise and file replay of the simulator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from selfsense import SelfsenseError, sim

RIPPLE_DIR = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "psu-ripple"


def noisy_config():
    cfg = sim.seed_board(supply=sim.trek(), noise=sim.emco_noise(seed=3))
    cfg.tones = [sim.Tone(12.0, 1e3), sim.Tone(3.0, 3e3, 0.2)]
    return cfg


def inputs():
    return dict(
        ca=lambda t: 200e-12 * (1 + 0.3 * np.sin(2 * np.pi * 5 * t)),
        rp=lambda t: 1e9 * (1 + t),
        command=sim.waveforms.sine(0.2, 5, offset=0.6),
        record=True,
    )


def test_blocks_of_any_size_give_the_same_stream():
    cfg = noisy_config()
    n = 9000
    whole = list(sim.stream(cfg, n, block=n, **inputs()))[0]
    for block in (1000, 777, 4096):
        parts = list(sim.stream(cfg, n, block=block, **inputs()))
        codes = np.concatenate([b.codes for b in parts])
        vj = np.concatenate([b.internals["vj"] for b in parts])
        assert np.array_equal(codes, whole.codes)
        assert np.array_equal(vj, whole.internals["vj"])
        assert [b.start for b in parts] == list(range(0, n, block))


def test_seed_reproduces_and_differs():
    cfg = noisy_config()
    a = sim.simulate(cfg, 0.05, **inputs())
    b = sim.simulate(cfg, 0.05, **inputs())
    assert np.array_equal(a.codes, b.codes)
    cfg.noise.seed = 4
    c = sim.simulate(cfg, 0.05, **inputs())
    assert not np.array_equal(a.codes, c.codes)


def test_adc_noise_level():
    cfg = sim.seed_board(noise=sim.NoiseConfig(seed=1, adc_rms=2.5 / 4096 * 3.0))
    cfg.tones = []
    run = sim.simulate(cfg, 0.5, ca=200e-12)
    sd = run.codes.astype(float).std(axis=0)
    assert np.all(np.abs(sd / np.sqrt(9 + 1 / 12) - 1) < 0.03), sd


def test_supply_ripple_level_follows_table():
    # ideal supply at 3.6 kV with the EMCO ripple table: vhv fluctuates by ≈ 30 V rms
    # (recorded at 1 MS/s: at 40 kS/s a 40 kHz ripple is sampled at one phase only)
    cfg = sim.upgrade_board(noise=sim.NoiseConfig(seed=1, ripple=sim.EMCO_RIPPLE_RMS), substeps=2)
    run = sim.simulate(cfg, 0.05, ca=200e-12, command=3600.0, record=True)
    assert abs(np.std(run.internals["vhv"]) / 30.0 - 1) < 0.02
    # load scaling halves it
    cfg.noise.supply_scale = 0.5
    run = sim.simulate(cfg, 0.05, ca=200e-12, command=3600.0, record=True)
    assert abs(np.std(run.internals["vhv"]) / 15.0 - 1) < 0.02


def test_lf_supply_noise_band_and_level():
    cfg = sim.seed_board(
        noise=sim.NoiseConfig(seed=2, lf=((0.0, 0.0), (4000.0, 4.0)), lf_cutoff=2e3)
    )
    run = sim.simulate(cfg, 2.0, ca=200e-12, command=2000.0, record=True)
    x = run.internals["vhv"] - 2000.0
    assert abs(np.std(x) / 2.0 - 1) < 0.05
    spec = np.abs(np.fft.rfft(x)) ** 2
    fr = np.fft.rfftfreq(x.size, 1 / cfg.fs)
    lo = spec[(fr > 10) & (fr < 500)].mean()
    hi = spec[(fr > 15e3) & (fr < 19e3)].mean()
    assert hi < lo / 30  # one pole at 2 kHz: ≈ 1/(1+(f/2k)^2)


def test_trek_slew_and_emco_timing():
    cfg = sim.seed_board(supply=sim.trek(), substeps=1)
    cfg.board = cfg.board.replace(fs=1e6, f=10e3)
    run = sim.simulate(
        cfg,
        50e-6,
        ca=200e-12,
        command=sim.waveforms.steps([10e-6], [0.0, 0.6]),
        record=True,
        settle=True,
    )
    v = run.internals["vhv"]
    slope = np.max(np.diff(v)) * cfg.fs
    # 350 V/µs, or less when the 12 mA limit binds on the series load capacitance
    assert 50e6 < slope <= 350e6 * 1.0001
    cfg = sim.seed_board(supply=sim.emco(), substeps=1)
    run = sim.simulate(
        cfg, 1.5, ca=200e-12, command=sim.waveforms.steps([0.1, 0.6], [0.0, 2.5, 0.0]), record=True
    )
    v = run.internals["vhv"]
    t = run.t
    first = t[np.argmax(v > 1.0)]
    assert abs(first - 0.1 - 0.040) < 1e-3  # dead time
    t10, t90 = t[np.argmax(v > 400)], t[np.argmax(v > 3600)]
    assert abs((t90 - t10) - 2.197 * 0.040) < 2e-3  # 10-90 % rise
    assert v[-1] > 100  # passive fall is slow (τ 0.35 s)


def test_waveforms():
    w = sim.waveforms
    t = np.linspace(0, 2, 2001)
    tr = w.trapezoid(0, 5500, period=1.0, rise=0.2, hold=0.3, fall=0.1)(t)
    assert tr[0] == 0 and tr.max() == 5500 and abs(tr[np.searchsorted(t, 0.1)] - 2750) < 1e-9
    assert np.allclose(w.ramp(1, 3, 0.5, 1.5)(np.array([0, 1.0, 2])), [1, 2, 3])
    assert np.array_equal(w.steps([1.0], [0, 7])(np.array([0.5, 1.0, 1.5])), [0, 7, 7])
    c = w.chirp(1.0, 1.0, 11.0, 1.0)(np.linspace(0, 1, 100001))
    assert abs(np.sum(np.diff(np.signbit(c).astype(int)) != 0) - 12) <= 1  # 6 cycles
    s = (w.sine(1000, 5, offset=3000) + 10.0)(np.array([0.05]))
    assert abs(s[0] - 4010) < 1e-9
    p = w.from_array([0, 1, 2], [0, 10, 20], periodic=True)(np.array([0.5, 3.5]))
    assert np.allclose(p, [5, 5])


def test_errors_name_the_parameter():
    cfg = sim.seed_board()
    with pytest.raises(SelfsenseError, match="ca"):
        sim.simulate(cfg, 0.001, ca=-1.0)
    for bad in (0, 1025, 2.5):
        with pytest.raises(SelfsenseError, match="substeps"):
            sim.simulate(sim.seed_board(substeps=bad), 0.001, ca=1e-10)
    with pytest.raises(SelfsenseError, match="rm"):
        cfg.board.replace(circuit={"rm": 0.0})
    s = sim.Simulator(sim.seed_board().to_dict())
    with pytest.raises(SelfsenseError, match="command"):
        s.process(3, np.array([0.0, np.nan, 0.0]), 1e-10)
    with pytest.raises(SelfsenseError, match="ca"):
        s.process(3, 0.0, np.ones(2) * 1e-10)
    assert s.sample_index == 0
    with pytest.raises(KeyError, match="bogus"):
        sim.Simulator({"noise": {"bogus": 1}})


@pytest.mark.skipif(
    not RIPPLE_DIR.is_dir(),
    reason=f"ripple recordings not found at {RIPPLE_DIR} (shared data absent)",
)
def test_ripple_files_read_and_replay():
    means, rms = [], []
    for kv in (2, 4, 6, 8):
        t, hv = sim.read_psu_ripple(RIPPLE_DIR / f"C80_Ripple_{kv}kV.lvm")
        assert t.size == 40000 and abs(t[1] - t[0] - 2.5e-6) < 1e-12
        means.append(hv.mean())
        rms.append(hv.std())
    # data README: mean ≈ 1.63 / 3.60 / 5.67 / 7.15 kV, ripple ≈ 11 / 30 / 62 / 675 V rms
    assert np.allclose(np.array(means) / 1e3, [1.63, 3.60, 5.67, 7.15], atol=0.01)
    assert np.allclose(rms, [11, 30, 62, 675], rtol=0.05)
    # replay into the simulator on top of a DC drive through the ideal supply
    rep = sim.ripple_replay(RIPPLE_DIR / "C80_Ripple_4kV.lvm")
    cfg = sim.seed_board(substeps=8)
    run = sim.simulate(cfg, 0.1, ca=200e-12, command=rep + 3600.0, record=True)
    assert abs(np.std(run.internals["vhv"]) / rms[1] - 1) < 0.05


def test_codes_dtype():
    cfg = sim.seed_board()
    a = sim.simulate(cfg, 0.01, ca=200e-12)
    b = sim.simulate(cfg, 0.01, ca=200e-12, dtype=np.int16)
    assert b.codes.dtype == np.int16 and np.array_equal(a.codes, b.codes.astype(np.uint32))
    cfg.board = cfg.board.replace(vm={"adc": {"bits": 24}})
    with pytest.raises(ValueError, match="cannot hold 24-bit"):
        sim.simulate(cfg, 0.01, ca=200e-12, dtype=np.uint16)
