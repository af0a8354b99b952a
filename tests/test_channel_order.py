"""The simulator, the pipeline and the recordings share one channel order, (Vnet, Vm):
simulated codes go into ``build_pipeline(...)`` as they come out, with no column glue.

Tolerances. With the tones carried exactly the simulator's own phasor error in the codes is
the chain's discretisation, ≤ 8.8e-6 at 40 kHz/1 kHz and 5.8e-7 at 1 MHz/10 kHz
(``sim.CHAIN_ERROR_CONSTANT``); what is left is the ADCs' quantisation. On a quiet board
the tone is sampled at the same phases every cycle, so the rounding error repeats with the
cycle and averages over one period's samples only (40 on the seed board, 100 on the
upgrade): the relative phasor error is about ``(LSB/√12)·√(2/P) / A`` for a tone of ``A``
codes. On the seed board (12 bits) Vm at 470 pF is ≈ 180 codes of amplitude → ≈ 2e-4; at
1 nF ≈ 1e-4; on the upgrade (16 bits, 100 kHz filter) every case is below 3e-5. 1e-3
relative on Ca is then ≥ 5× the quantisation limit (measured: 1.4e-5 and 1.3e-4 on the
seed board, ≤ 2e-5 on the upgrade) and far below what a swapped pair gives (the solve
fails outright).
"""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from selfsense import sim
from selfsense.calibration import fit
from selfsense.pipeline import build_pipeline, records

CA_TOL = 1e-3  # relative; see the module docstring

BOARDS = {"seed": (sim.seed_board, 400), "upgrade": (sim.upgrade_board, 1000)}


def _pipeline(cfg, window, **kw):
    return build_pipeline(window_length=window, board=cfg.board, **kw)


@pytest.mark.parametrize(
    "board, ca",
    [("seed", 470e-12), ("seed", 1e-9), ("upgrade", 200e-12), ("upgrade", 1e-9)],
)
def test_simulated_codes_go_straight_into_the_pipeline(board, ca):
    build, window = BOARDS[board]
    cfg = build()
    run = sim.simulate(cfg, 20 * window / cfg.fs, ca=ca)
    r = records(_pipeline(cfg, window).process(run.codes.astype(np.int32)))
    assert r["ca"].size == 20
    assert np.all(r["solve_status"] == 0)
    assert np.max(np.abs(r["ca"] / ca - 1)) < CA_TOL
    # column 0 is Vnet: its de-embedded phasor is the generator's 12 V
    assert np.allclose(np.abs(r["vnet"]), 12.0, rtol=1e-3)
    # the same codes with the columns swapped do not solve: the test sees the order
    swapped = np.ascontiguousarray(run.codes[:, ::-1]).astype(np.int32)
    bad = records(_pipeline(cfg, window).process(swapped))
    assert np.all(bad["solve_status"] != 0)


def test_streamed_blocks_are_the_pipelines_columns():
    cfg = sim.seed_board()
    pipe = _pipeline(cfg, 400)
    out = [
        records(pipe.process(b.codes))["ca"]
        for b in sim.stream(cfg, 8000, ca=1e-9, block=1234, dtype=np.int16)
    ]
    ca = np.concatenate(out)
    assert ca.size == 20 and np.max(np.abs(ca / 1e-9 - 1)) < CA_TOL


def test_codes_to_calibration_to_control():
    """Codes → Ca → :func:`selfsense.calibration.fit` → calibrated pipeline with a PID.

    Ca swings 400-900 pF at 0.5 Hz; the controlled variable is a known quadratic of Ca.
    The x error follows the Ca error (≤ 1.6e-3 relative at 400 pF, the quantisation limit
    of the module docstring at the sweep's low end, 0.15 × the 1 nF tone); 5e-3 of the
    span bounds it with margin.
    """
    cfg = sim.seed_board()
    window = 400
    f_ca = 0.5

    def ca_of(t):
        return 650e-12 + 250e-12 * np.sin(2 * np.pi * f_ca * t)

    def x_of(c):
        return 2e-3 + 1.5e7 * (c - 400e-12) + 2e16 * (c - 400e-12) ** 2

    run = sim.simulate(cfg, 2.0, ca=ca_of)
    sensed = records(_pipeline(cfg, window).process(run.codes))
    t = (np.arange(sensed["ca"].size) * window + (window - 1) / 2) / cfg.fs
    x_true = x_of(ca_of(t))
    cal = fit(sensed["ca"], x_true, "poly2")
    kp, r = 1e4, 5e-3
    pid = dict(kp=kp, ki=0.0, kd=0.0, out_min=-1e6, out_max=1e6)
    pipe = _pipeline(cfg, window, calibration=cal, pid=pid)
    pipe.setpoint = r
    q = records(pipe.process(run.codes))
    span = np.ptp(x_true)
    assert np.max(np.abs(q["x"] - x_true)) < 5e-3 * span
    np.testing.assert_allclose(q["x"], cal(q["ca"]), rtol=1e-12)
    # a proportional controller on the calibrated variable: command = kp (r − x)
    np.testing.assert_allclose(q["command"], kp * (r - q["x"]), rtol=1e-9, atol=1e-9)


def test_a_simulate_recording_is_vnet_then_vm(tmp_path):
    """``selfsense simulate`` writes codes (Vnet, Vm) and names them so in its metadata."""
    from selfsense.cli import main
    from selfsense.io import load

    out = tmp_path / "sim.npz"
    argv = ["simulate", "--duration", "0.05", "-o", str(out), "--quiet", "--no-noise"]
    argv += ["--transducer", "capacitor", "--capacitance", "1e-9", "--hv", "dc"]
    assert main(argv) == 0
    rec = load(str(out))
    assert rec.meta["channels"] == ["vnet", "vm"]
    codes = np.asarray(rec.columns["codes"])
    cfg = sim.seed_board()
    assert (rec.meta["fs"], rec.meta["f"]) == (cfg.fs, cfg.resolved_tones[0].frequency)
    window = 400
    r = records(_pipeline(cfg, window).process(np.ascontiguousarray(codes, dtype=np.int32)))
    ca_true = np.asarray(rec.columns["ca_true"])[window - 1 :: window][: r["ca"].size]
    assert np.all(r["solve_status"] == 0)
    assert np.max(np.abs(r["ca"] / ca_true - 1)) < CA_TOL
    with zipfile.ZipFile(out) as z:
        assert json.loads(z.read("meta.json"))["meta"]["channels"] == ["vnet", "vm"]


def test_adc_noise_is_given_in_the_codes_order():
    # adc_rms = (Vnet, Vm): noise on one channel only shows in that column of the codes
    quiet = sim.simulate(sim.seed_board(), 0.01, ca=470e-12).codes.astype(float)
    for col, rms in ((0, (5e-3, 0.0)), (1, (0.0, 5e-3))):
        cfg = sim.seed_board(noise=sim.NoiseConfig(seed=3, adc_rms=rms))
        noisy = sim.simulate(cfg, 0.01, ca=470e-12).codes.astype(float)
        d = noisy - quiet
        lsb = 2.5 / 4096
        assert np.std(d[:, col]) * lsb == pytest.approx(5e-3, rel=0.1)  # 400 samples
        assert np.all(d[:, 1 - col] == 0.0)
