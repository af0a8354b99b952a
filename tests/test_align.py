"""Recording alignment: known lags through irregular sampling, clock offsets, sign flips
and drifts; refusal when a periodic drive makes the lag ambiguous; CSV loading; and the
real EMCO C80 recordings."""

from __future__ import annotations

import numpy as np
import pytest
from _data import DATA_ROOT  # noqa: E402
from selfsense import SelfsenseError
from selfsense.align import AlignmentError, align, onset_time, pair, refine_lag, resample
from selfsense.io import Recording, emco_c80_loads, load_emco_c80, read_csv_recording

DATA = DATA_ROOT / "emco-c80"


def _stroke(t, *, t_on=8.0, period=20.0, rest=True, seed=0):
    """HASEL-like displacement, m: at rest until ``t_on``, then a train of smoothed pulses
    (fast rise, slower fall), amplitudes varying from cycle to cycle."""
    rng = np.random.default_rng(seed)
    amps = 1e-3 * (1 + 0.15 * rng.standard_normal(64))
    tau = np.where(t < t_on, -1.0, t - t_on) if rest else t + 3.3 * period
    k = np.floor(np.maximum(tau, 0) / period).astype(int)
    ph = np.mod(np.maximum(tau, 0), period) / period
    on = 1 / (1 + np.exp(-(ph - 0.05) / 0.015))
    off = 1 / (1 + np.exp((ph - 0.5) / 0.04))
    d = amps[np.clip(k, 0, 63)] * on * off
    if rest:
        d = np.where(tau < 0, 0.0, d)
    return d


def _board_and_laser(
    lag, *, sign=-1, period=20.0, rest=True, seed=0, duration=240.0, smooth_random=False, t_on=None
):
    """Board (capacitance-like, irregular ~60 Hz with gaps) and laser (100 Hz, sign, offset,
    drift) of the same motion, with ``t_board = t_laser + lag``. By default the drive starts
    8 s after both instruments are recording (the real protocol)."""
    if t_on is None:
        t_on = max(8.0, 4.4 - lag + 8.0)
    rng = np.random.default_rng(seed + 100)
    # board clock: starts 4.4 s in, jittered intervals, a few dropped stretches
    dt = rng.uniform(0.010, 0.025, int(duration * 70))
    tb = 4.4 + np.cumsum(dt)
    tb = tb[tb < duration + 30]
    drop = rng.choice(tb.size, 40, replace=False)
    keep = np.ones(tb.size, bool)
    for i in drop:
        keep[i : i + 6] = False  # gaps up to ~0.15 s, like the real board
    tb = tb[keep]
    tl = np.arange(0, duration, 0.01)
    if smooth_random:
        # a non-periodic motion: low-passed noise (one unique best lag)
        grid = np.arange(-100, duration + 100, 0.05)
        w = np.convolve(rng.standard_normal(grid.size), np.hanning(81), "same")
        motion = lambda t: 1e-4 * np.interp(t, grid, w)  # noqa: E731
    else:
        motion = lambda t: _stroke(t, t_on=t_on, period=period, rest=rest, seed=seed)  # noqa: E731
    # true time = laser clock (t_board = t_true + lag)
    d_b = motion(tb - lag)
    cap = 110 + 9e4 * d_b + 2e7 * d_b**2 + rng.normal(0, 0.4, tb.size)  # monotone, nonlinear, a.u.
    las = (
        sign * motion(tl) * 1e3 + 7.8 + 1e-4 * tl + rng.normal(0, 2e-3, tl.size)
    )  # mm, offset and drift
    return Recording.series(tb, cap, name="DFT output", unit="a.u."), Recording.series(
        tl, las * 1e-3, name="displacement", unit="m"
    )


# ---------------------------------------------------------------------------------------
# resampling and features


def test_resample_linear_exact_and_gaps_masked():
    t = np.array([0.0, 0.1, 0.25, 0.3, 1.5, 1.6])
    x = 2 * t + 1
    g, v = resample(t, x, 20.0, max_gap=0.5)
    assert g[0] == 0.0 and g[-1] == pytest.approx(1.6) and g.size == 33
    ok = np.isfinite(v)
    np.testing.assert_allclose(v[ok], 2 * g[ok] + 1, atol=1e-12)
    assert np.all(~ok[(g > 0.3 + 1e-9) & (g < 1.5 - 1e-9)])  # inside the 1.2 s gap
    with pytest.raises(SelfsenseError):
        resample(t, x, 0.0)


def test_onset_time_of_a_step_and_of_a_record_that_starts_actuated():
    t = np.arange(0, 20, 0.01)
    x = np.where(t < 7.3, 0.0, 1.0) + 0.01 * np.sin(t)
    assert onset_time(t, x) == pytest.approx(7.3, abs=0.011)
    assert onset_time(t, -x, direction=-1) == pytest.approx(7.3, abs=0.011)
    # inverted, the record starts "actuated" for 7 s: no onset
    assert onset_time(t, -x) is None
    assert onset_time(t, np.ones_like(t)) is None


def test_recording_sorts_dedups_and_drops_bad_times():
    r = Recording.series([0.2, 0.1, np.nan, 0.1, 0.3], [2, 1, 9, 5, 3], name="x")
    np.testing.assert_array_equal(r.t, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(r.x, [1, 2, 3])
    assert r.meta["dropped_nonfinite_time"] == 1 and r.meta["dropped_duplicate_time"] == 1
    with pytest.raises(SelfsenseError):
        Recording.series([1.0], [1.0])


def test_csv_loaders(tmp_path):
    (tmp_path / "capacitance_5g.csv").write_text("value,time\n100.5,1.0\n101.5,1.02\nnan,1.04\n")
    (tmp_path / "laser_5g.csv").write_text("1.5,0\n2.5,0.01\n3.0,0.02\n")
    (tmp_path / "laser_9g.csv").write_text("1,0\n")  # no partner: not a load
    assert emco_c80_loads(tmp_path) == ["5g"]
    cap, las = load_emco_c80(tmp_path, "5g")
    assert cap.meta["skip_header"] == 1 and np.isnan(cap.x[-1]) and cap.unit == "a.u."
    np.testing.assert_allclose(las.x, [1.5e-3, 2.5e-3, 3.0e-3])  # mm -> m
    assert las.unit == "m" and las.meta["load"] == "5g"
    r = read_csv_recording(tmp_path / "laser_5g.csv", value_col=1, time_col=0)
    np.testing.assert_allclose(r.t, [1.5, 2.5, 3.0])


# ---------------------------------------------------------------------------------------
# known lags


@pytest.mark.parametrize("lag", [37.3, -23.71, 4.05])
def test_periodic_drive_known_lag_recovered_with_onset(lag):
    board, laser = _board_and_laser(lag, sign=-1)
    al = align(board, laser, max_lag=60)
    assert not al.ambiguous
    assert al.sign == -1
    assert al.lag == pytest.approx(lag, abs=0.02)  # ~15 ms jittered board sampling: within 20 ms
    assert al.method == "correlation+onset"  # periodic: correlation alone was not enough
    assert al.peak_ratio < 1.1
    assert al.onset_agreement < 1.0
    assert al.rate == pytest.approx(board.median_rate)
    p = pair(board, laser, al, apply_sign=True)
    assert np.corrcoef(p.x, p.y)[0, 1] > 0.97
    ref = refine_lag(board, laser, al)
    assert ref.lag == pytest.approx(lag, abs=0.005) and ref.correlation_lag == al.lag
    assert ref.method == "correlation+onset+fit" and ref.fit_r2 > 0.999


def test_nan_values_and_unsorted_rows_are_survived():
    board, laser = _board_and_laser(37.3, sign=-1)
    rng = np.random.default_rng(11)
    xb = board.x.copy()
    xb[rng.choice(xb.size, 200, replace=False)] = np.nan  # dropped DFT frames
    perm = rng.permutation(xb.size)  # rows out of order (e.g. a merged log)
    noisy = Recording.series(board.t[perm], xb[perm], name="DFT output")
    al = align(noisy, laser, max_lag=60)
    assert al.lag == pytest.approx(37.3, abs=0.02) and al.sign == -1
    p = pair(noisy, laser, al)
    assert np.all(np.isfinite(p.x)) and np.all(np.isfinite(p.y)) and p.n_dropped >= 200


def test_non_periodic_motion_correlation_alone():
    board, laser = _board_and_laser(-31.234, sign=1, smooth_random=True)
    al = align(board, laser, max_lag=60, onset=None)
    assert al.method == "correlation" and not al.ambiguous
    assert al.sign == 1 and al.peak_ratio > 1.5
    assert al.lag == pytest.approx(-31.234, abs=0.01)


def test_rate_is_chosen_and_reported():
    board, laser = _board_and_laser(12.5)
    al = align(board, laser, max_lag=40, rate=50.0)
    assert al.rate == 50.0 and al.lag == pytest.approx(12.5, abs=0.05)
    assert al.to_dict()["rate"] == 50.0 and len(al.to_dict()["candidates"]) <= 10


# ---------------------------------------------------------------------------------------
# refusal


def test_periodic_without_a_start_is_refused():
    board, laser = _board_and_laser(37.3, rest=False)
    with pytest.raises(AlignmentError, match="ambiguous") as ei:
        align(board, laser, max_lag=60)
    assert ei.value.alignment is not None and ei.value.alignment.ambiguous
    al = align(board, laser, max_lag=60, on_ambiguous="flag")
    assert al.ambiguous and al.reason and al.peak_ratio < 1.1
    assert isinstance(ei.value, SelfsenseError) and isinstance(ei.value, ValueError)


def test_a_record_that_begins_between_pulses_is_refused():
    # the board starts recording 20 s after the drive did, just before its second pulse:
    # its first pulse looks like a start of actuation, but it is not the laser's first
    board, laser = _board_and_laser(-23.71, t_on=8.0)
    with pytest.raises(AlignmentError, match="no start of actuation"):
        align(board, laser, max_lag=60)


def test_periodic_refused_when_onset_disabled():
    board, laser = _board_and_laser(37.3)
    with pytest.raises(AlignmentError, match="onset disambiguation is off"):
        align(board, laser, max_lag=60, onset=None)


def test_window_that_excludes_the_true_lag_is_refused_not_answered():
    board, laser = _board_and_laser(37.3)
    # (-15, 15) holds a periodic copy of the peak (37.3 - 40 = -2.7) but not the true lag
    with pytest.raises(AlignmentError):
        align(board, laser, window=(-15.0, 15.0))


def test_unrelated_streams_are_refused():
    rng = np.random.default_rng(3)
    t = np.arange(0, 100, 0.02)
    a = Recording.series(t, np.convolve(rng.standard_normal(t.size), np.ones(25), "same"))
    b = Recording.series(t, np.convolve(rng.standard_normal(t.size), np.ones(25), "same"))
    with pytest.raises(AlignmentError, match="min_correlation"):
        align(a, b, max_lag=20)


def test_refine_refuses_an_ambiguous_alignment():
    board, laser = _board_and_laser(37.3, rest=False)
    al = align(board, laser, max_lag=60, on_ambiguous="flag")
    with pytest.raises(AlignmentError, match="ambiguous"):
        refine_lag(board, laser, al)


def test_bad_arguments():
    board, laser = _board_and_laser(5.0)
    for kw in (
        {"sign": 2},
        {"on_ambiguous": "warn"},
        {"onset": "up"},
        {"window": (5.0, 1.0)},
        {"detrend": "cubic"},
    ):
        with pytest.raises(SelfsenseError):
            align(board, laser, **kw)


# ---------------------------------------------------------------------------------------
# the real recordings


@pytest.mark.skipif(
    not DATA.is_dir(),
    reason=f"real recordings not found at {DATA} (set SELFSENSE_DATA to the folder of the shared data)",
)
def test_real_recordings_align():
    loads = emco_c80_loads(DATA)
    assert set(loads) >= {"0g", "137g", "137add20g", "137add50g", "137add100g"}
    for load in loads:
        cap, las = load_emco_c80(DATA, load)
        al = align(cap, las)
        assert not al.ambiguous and al.sign == 1, (load, str(al))
        assert 3.0 < al.lag < 8.0, (load, str(al))  # the board clock runs ~4-7 s ahead
        assert al.correlation > 0.9 and al.onset_agreement < 2.0, (load, str(al))
        # correlation alone is periodic-ambiguous on these files: it must refuse, not guess
        with pytest.raises(AlignmentError):
            align(cap, las, onset=None)
        # a window around the answer settles it on correlation alone, and agrees
        near = align(cap, las, window=(al.lag - 8, al.lag + 8), onset=None)
        assert near.lag == pytest.approx(al.lag, abs=1e-9)
