"""The paper's experiments in simulation (`selfsense.experiments`): executor determinism and
reduced-size runs of every experiment in stated physical ranges."""

from __future__ import annotations

import concurrent.futures as cf
import importlib.util

import numpy as np
import pytest
from selfsense.experiments import (
    Trial,
    fig2b,
    fig2d,
    fig3,
    fig5,
    run_trials,
    sense_trial,
    trial_seed,
    trials,
)


def _tiny_tasks():
    conds = [
        (
            (d, "freq", f),
            dict(experiment="fig3", device=d, amplitude=2500.0, frequency=f, cycles=1, lead=0.05),
        )
        for d in ("peano", "folded")
        for f in (4.0, 5.0)
    ]
    return trials(conds, 2, base_seed=11)


def _same(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert ra["key"] == rb["key"] and ra["seed"] == rb["seed"]
        for k in ("t", "ca", "c_true", "x_true", "hv"):
            assert np.array_equal(ra[k], rb[k], equal_nan=True), k


@pytest.fixture(scope="module")
def reference():
    return run_trials(sense_trial, _tiny_tasks(), executor="local", progress=False)


def test_seeds_are_stable_and_distinct():
    assert trial_seed(3, "a", 1) == trial_seed(3, "a", 1)
    ts = trials([(("x",), {}), (("y",), {})], 3, base_seed=5)
    assert [t.key for t in ts] == [("x", 0), ("x", 1), ("x", 2), ("y", 0), ("y", 1), ("y", 2)]
    assert len({t.seed for t in ts}) == 6
    assert all(0 <= t.seed < 2**63 for t in ts)


def test_different_seeds_give_different_noise(reference):
    a, b = reference[0], reference[1]  # same condition, trials 0 and 1
    assert a["key"][:-1] == b["key"][:-1]
    assert np.array_equal(a["x_true"], b["x_true"])  # same plant
    assert not np.array_equal(a["ca"], b["ca"])  # independent ADC noise


def test_process_pool_matches_serial(reference):
    out = run_trials(sense_trial, _tiny_tasks(), executor="process", workers=2, progress=False)
    _same(reference, out)


def test_given_executor_and_progress_bar_match_serial(reference):
    with cf.ThreadPoolExecutor(2) as ex:
        out = run_trials(sense_trial, _tiny_tasks(), executor=ex, progress=True)
    _same(reference, out)


@pytest.mark.skipif(
    importlib.util.find_spec("distributed") is None,
    reason="dask.distributed not installed (pip install 'selfsense[dask]')",
)
@pytest.mark.slow
def test_dask_local_cluster_matches_serial(reference):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from distributed import LocalCluster

        with LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster:
            out = run_trials(
                sense_trial, _tiny_tasks(), scheduler=cluster.scheduler_address, progress=False
            )
    _same(reference, out)


def test_unknown_executor_is_refused():
    with pytest.raises(ValueError, match="executor"):
        run_trials(sense_trial, [Trial(("x",), {}, 0)], executor="gpu", progress=False)


def test_fig2b_dea_tracks_the_lambda4_model():
    r = fig2b(noise=False, duration=6.0)
    assert r["rmse"] < 0.05  # paper 0.0299
    assert 0.30 < r["peak_model"] < 0.45  # λr(4.4 kV)^4 - 1 = 0.39
    assert abs(r["peak_sensed"] - r["peak_model"]) < 0.02
    assert fig2b(noise=True, duration=6.0)["rmse"] < 0.05


def test_fig2d_stretch_sensor():
    r = fig2d(duration=6.0)
    assert r["rmse"] < 0.02  # paper 0.0048
    assert 0.1 < r["range"] < 0.3  # 0-12 mm on the 65 mm mount


@pytest.mark.slow
def test_fig3_hasel_calibration_reduced():
    r = fig3(
        n_trials=2,
        amplitudes=(1500.0, 2500.0),
        frequencies=(0.5, 1.0, 5.0),
        cycles=2,
        progress=False,
    )
    assert r["n_runs"] == 2 * 5 * 2
    for name, D in r["devices"].items():
        assert D["r2"] > 0.95, name  # paper 0.992 / 0.987
        A, F = D["amplitude"], D["frequency"]
        assert np.all(A["nrmse_mean"] < 0.10), name  # paper ≈ 0.04
        assert np.all(F["nrmse_mean"][F["values"] <= 1.0] < 0.10), name  # paper < 0.10 up to 1 Hz
        assert F["nrmse_mean"][-1] > F["nrmse_mean"][0]  # worse at 5 Hz
        assert abs(F["lag_deg_mean"][-1]) > abs(F["lag_deg_mean"][0])  # phase grows with frequency
        assert np.all(np.isfinite(F["nrmse_std"]))
        assert 1.0 < D["range_mm"] < 30.0


@pytest.mark.slow
def test_fig5_noise_and_detection():
    r = fig5(cycles=1)
    n = r["noise_pp_pF"]
    assert 0.05 < n["no_hv_0g"] < 5.0  # paper ≈ 1 pF p-p without HV
    assert all(np.isfinite(v) for v in n.values())
    assert r["detect_20g_retained"]["detected"]  # re-activated at 0 V by the retained charge
    assert np.nanmax(r["ca"]) > 10 * np.nanmin(r["ca"])  # the trapezoid zips the actuator
