"""Seed Figs. 4 and 6 in simulation (`selfsense.experiments.realtime`, `.emco`): the
calibration inside the core pipeline, the EMCO C80 runs through the circuit simulator and
the distortion above 3.3 kV, and executor independence. Short runs (< 30 s in all)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from selfsense import sim
from selfsense.calibration import fit
from selfsense.experiments import Trial, run_trials
from selfsense.experiments.emco import (
    ABOVE,
    BELOW,
    ONSET,
    _bin_error,
    emco_run,
    fig6_hv,
    fig6_trial,
    opposing_tone_phase,
    vm_transfers,
)
from selfsense.experiments.realtime import LEAD, fig4, fig4_hv, fig4_trial
from selfsense.transducers import PeanoHasel, weight

RIPPLE_DIR = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "psu-ripple"


@pytest.fixture(scope="module")
def peano_cal():
    """A poly2 C → x map of the 200 g Peano-HASEL from its quasi-static curve (0-6 kV)."""
    dev = PeanoHasel()
    q = dev.quasi_static(np.linspace(0.0, 6000.0, 200), weight(0.2))
    return fit(q.capacitance, q.displacement, "poly2", robust=None)


def _numpy_poly(cal, ca):
    p = cal.params
    return np.polynomial.polynomial.polyval(
        (np.asarray(ca) - p["centre"]) / p["scale"], p["coeffs"]
    )


def test_fig4_drive_follows_the_paper():
    hv = fig4_hv("rising", 20.0)
    t = np.linspace(LEAD, LEAD + 20.0, 200_001)
    v = hv(t)
    # 3.25 kV offset, amplitude 0.5 kV at the start and 2.25 kV at the end
    assert hv(np.array([0.0]))[0] == pytest.approx(3250.0)
    assert 3250.0 + 2150.0 < v.max() <= 3250.0 + 2250.0  # the last crest, just before the end
    assert 500.0 < v[:20_000].max() - 3250.0 < 675.0  # first 2 s: amplitude 0.5 → 0.675 kV
    # frequency 0.1 → 2 Hz: 21 cycles of a linear chirp over 20 s (0.1·20 + 1.9·20/2)
    crests = np.count_nonzero((v[1:-1] > v[:-2]) & (v[1:-1] >= v[2:]))
    assert crests == 21
    with pytest.raises(ValueError, match="case"):
        fig4_hv("up", 10.0)
    with pytest.raises(ValueError, match="duration"):
        fig4_hv("rising", 0.0)


def test_fig4_pipeline_output_is_the_calibration_on_its_own_capacitance(peano_cal):
    params = dict(device="peano", case="constant", duration=3.0, calibration=peano_cal)
    r = fig4_trial(Trial(("t",), dict(params, chunk=250), 11))
    fin = np.isfinite(r["ca"])
    assert fin.mean() > 0.99
    # the core pipeline's x equals the polynomial evaluated independently (NumPy) on its Ca
    np.testing.assert_allclose(
        r["x_est"][fin], _numpy_poly(peano_cal, r["ca"][fin]), rtol=0, atol=1e-12
    )
    # and it tracks the truth: a quasi-static map on a 0.1-0.7 Hz sweep, within 6 % of the range
    k = r["t"] > LEAD
    err = np.sqrt(np.mean((r["x_est"][k] - r["x_true"][k]) ** 2)) / np.ptp(r["x_true"][k])
    assert 0.0 < err < 0.06
    # chunking the stream differently gives the same windows (to rounding)
    r2 = fig4_trial(Trial(("t",), dict(params, chunk=None), 11))
    np.testing.assert_allclose(r2["x_est"], r["x_est"], rtol=0, atol=1e-12)


def test_fig4_reports_rmse_and_percent(peano_cal):
    r = fig4(
        "seed",
        n_trials=2,
        calibrations={"peano": peano_cal},
        devices=("peano",),
        cases=("falling",),
        duration=3.0,
        executor="local",
        progress=False,
    )
    C = r["cases"][("peano", "falling")]
    assert C["paper"] == (0.04, 1.50) and C["panel"] == "e"
    m, s = C["rmse_mm"]
    pm, ps = C["percent"]
    # percent error is 100·RMSE/range, per trial; the trials differ by their ADC noise only
    assert pm == pytest.approx(100 * m / C["range_mm"], rel=0.02)
    assert 0.05 < pm < 6.0 and 0.0 < ps < 0.1 * pm
    assert r["core_max_abs_diff_m"] == 0.0  # the same core map in the pipeline and in Calibration


def _nodal_transfers(network, f, ca):
    """Oracle: Vm/Vg and Vm/Vhv by nodal analysis of seed Fig. S1 (Zener off), independent
    of the core's forward model that :func:`vm_transfers` uses. The supply's output network
    (Rpp and Rps + Cf, and any source resistance) hangs between the supply node and the HV
    source, as in the simulator."""
    w = 2 * math.pi * f
    c, s = network.circuit, network.supply
    y_rm, y_ct = 1 / c.rm, 1j * w * c.ct
    y_a = 1 / (c.rs + 1 / (1j * w * ca))
    y_pp = 0.0 if math.isinf(s.rpp) else 1 / s.rpp
    y_src = 0.0 if math.isinf(s.r_source) else 1 / s.r_source
    y_s = 1 / (s.rps + 1 / (1j * w * s.cf))
    y_sup = y_pp + y_src + y_s
    a = np.array([[y_rm + y_ct + y_a, -y_a], [-y_a, y_a + y_sup]])
    from_gen = np.linalg.solve(a, [y_rm, 0.0])
    from_hv = np.linalg.solve(a, [0.0, y_sup])
    return complex(1 - from_gen[0]), complex(-from_hv[0])


@pytest.mark.parametrize(
    "net",
    [sim.Board.seed(), sim.Board.seed().replace(circuit={"rs": 50.0}, supply={"rpp": math.inf})],
)
@pytest.mark.parametrize("f, ca", [(1e3, 1e-9), (1.5e3, 1e-10), (1e4, 470e-12)])
def test_vm_transfers_match_nodal_analysis(net, f, ca):
    got, want = vm_transfers(net, f, ca), _nodal_transfers(net, f, ca)
    assert got[0] == pytest.approx(want[0], rel=1e-12)
    assert got[1] == pytest.approx(want[1], rel=1e-12)


def test_vm_transfers_match_the_ac_solution_and_the_simulator():
    net = sim.Board.seed()
    h_gen, h_hv = vm_transfers(net, 1e3, 1e-9)
    assert h_gen == pytest.approx(complex(sim.ac_solution(net, 1e3, 1e-9)["vm"]), rel=1e-12)
    # the HV-side transfer against the time-domain simulator: 1 V at 1.5 kHz on an ideal supply
    cfg = sim.seed_board()
    n = 1600  # 40 ms: 40 cycles of the 1 kHz tone, 60 of the 1.5 kHz one
    t = np.arange(n) / cfg.fs
    run = sim.simulate(
        cfg,
        n / cfg.fs,
        ca=1e-9,
        command=lambda tt: 3000.0 + np.cos(2 * np.pi * 1.5e3 * tt),
        record=True,
    )
    vm = run.internals["vm"]
    z = 2 * np.mean(vm * np.exp(-2j * np.pi * 1.5e3 * t))
    assert z == pytest.approx(vm_transfers(net, 1.5e3, 1e-9)[1], rel=0.02)
    # the opposing phase: the two contributions at Vm subtract in magnitude
    phi = opposing_tone_phase(net, 1e3, 1e-9)
    total = 12.0 * h_gen * np.exp(1j * phi) + 1.0 * h_hv
    assert abs(total) == pytest.approx(12.0 * abs(h_gen) - abs(h_hv), rel=1e-12)
    with pytest.raises(ValueError, match="ca"):
        vm_transfers(net, 1e3, 0.0)


def test_emco_c80_noise_preset():
    n = sim.emco_c80_noise(3, interference_frequency=1e3, onset=3300.0, slope=1e-3, v_top=8000.0)
    assert n.lf == sim.EMCO_LF_RMS and n.ripple_frequency == 1e3
    assert n.ripple == ((3300.0, 0.0), (8000.0, pytest.approx(4.7)))
    assert sim.emco_c80_noise(3).ripple == ()
    with pytest.raises(ValueError, match="onset"):
        sim.emco_c80_noise(interference_frequency=1e3, onset=9000.0)


@pytest.mark.skipif(not RIPPLE_DIR.is_dir(), reason=f"ripple recordings not found at {RIPPLE_DIR}")
def test_emco_lf_table_is_what_the_ripple_files_say():
    got = []
    for kv in (2, 4, 6, 8):
        t, v = sim.read_psu_ripple(RIPPLE_DIR / f"C80_Ripple_{kv}kV.lvm")
        x = v - v.mean()
        X = np.fft.rfft(x)
        f = np.fft.rfftfreq(x.size, float(np.median(np.diff(t))))
        band = (f > 0) & (f <= 2000.0)
        got.append((float(v.mean()), float(np.sqrt(2 * np.sum(np.abs(X[band]) ** 2)) / x.size)))
    for (v_tab, rms_tab), (v_got, rms_got) in zip(sim.EMCO_LF_RMS[1:], got, strict=True):
        assert v_got == pytest.approx(v_tab, abs=1.0)
        assert rms_got == pytest.approx(rms_tab, abs=0.01)


def test_fig6_drive_and_bad_input():
    hv = fig6_hv("falling", 40.0)
    v = hv(np.linspace(1.0, 41.0, 40_001))
    assert v.max() == pytest.approx(
        2300.0 + 1500.0 * (1 - 2.5 / 40.0), abs=2.0
    )  # first crest ≈ 2.5 s in
    assert hv(np.array([41.0]))[0] == pytest.approx(2300.0)
    with pytest.raises(ValueError, match="config"):
        emco_run("constant", 1.0, config="fast")
    with pytest.raises(ValueError, match="preset"):
        emco_run("constant", 1.0, preset="emco_noise", interference=dict(frequency=1e3))


@pytest.fixture(scope="module")
def constant_runs():
    """The constant-amplitude case, one 0.1 Hz cycle's first half (peak 3.8 kV at 2.5 s)."""
    kw = dict(case="constant", duration=4.0, config="seed", seed=3)
    return emco_run(**kw), emco_run(interference=dict(frequency=1e3, onset=ONSET, slope=1e-3), **kw)


def test_fig6_distortion_appears_above_the_onset_and_not_below(constant_runs):
    plain, osc = constant_runs
    assert osc["hv"].max() > ABOVE[1] - 50.0 and osc["hv"].min() < BELOW[1]
    # the circuit simulator's readout without the oscillation: no bend above 3.3 kV
    assert abs(_bin_error(plain, *BELOW)) < 1.0 and abs(_bin_error(plain, *ABOVE)) < 1.5
    # with it: the same below (identical noise stream, no oscillation there) ...
    assert _bin_error(osc, *BELOW) == pytest.approx(_bin_error(plain, *BELOW), abs=1e-6)
    # ... and pulled down above: 0.2-0.5 V rms against ≈ 2.5 V of signal at Vm
    assert -12.0 < _bin_error(osc, *ABOVE) < -2.0
    # the actuator feels the oscillation too (it is on the HV), but < 0.5 V rms on 3.8 kV
    # moves its capacitance by less than 1e-4: the readout error is the sensing's
    np.testing.assert_allclose(osc["c_true"], plain["c_true"], rtol=1e-4)


def test_fig6_larger_sensing_sine_clips_on_the_stock_clamp():
    kw = dict(case="constant", duration=0.5, config="seed", seed=1, amplitude=24.0)
    stock = emco_run(**kw)
    raised = emco_run(zener_v=30.0, **kw)
    assert np.mean(~np.isfinite(stock["ca"][stock["t"] > 0.1])) > 0.9
    ok = raised["t"] > 0.1
    assert np.all(np.isfinite(raised["ca"][ok]))
    assert np.median(np.abs(raised["ca"][ok] / raised["c_true"][ok] - 1)) < 0.05


def test_fig4_and_fig6_trials_identical_across_executors(peano_cal):
    import concurrent.futures as cf
    import pickle

    t4 = Trial(
        ("f4", 0), dict(device="peano", case="rising", duration=1.0, calibration=peano_cal), 21
    )
    t6 = [
        Trial(
            ("f6", 0),
            dict(case="falling", duration=0.5, config="seed", interference=dict(frequency=1e3)),
            22,
        ),
        Trial(("f6", 1), dict(case="rising", duration=0.5, config="seed"), 23),
    ]
    keys = ("t", "ca", "c_true", "x_true", "hv")
    # Fig. 6: serial against a process pool (the tasks travel pickled to the workers)
    local = run_trials(fig6_trial, t6, executor="local", progress=False)
    pooled = run_trials(fig6_trial, t6, executor="process", workers=2, progress=False)
    for a, b in zip(local, pooled, strict=True):
        for k in keys:
            np.testing.assert_array_equal(a[k], b[k])
    assert not math.isclose(float(np.nanmean(local[0]["ca"])), float(np.nanmean(local[1]["ca"])))
    # Fig. 4: serial against a thread pool, and a pickled round trip of the task (calibration inside)
    a = run_trials(fig4_trial, [t4], executor="local", progress=False)[0]
    with cf.ThreadPoolExecutor(2) as pool:
        b = run_trials(fig4_trial, [t4, t4], executor=pool, progress=False)[1]
    c = fig4_trial(pickle.loads(pickle.dumps(t4)))
    for other in (b, c):
        for k in keys + ("x_est",):
            np.testing.assert_array_equal(a[k], other[k])
