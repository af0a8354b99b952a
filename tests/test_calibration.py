"""Calibration fitting: known answers, robustness, the core map against its reference,
serialisation, the C header (compiled and run), and the real EMCO C80 recordings."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess

import numpy as np
import pytest
from _data import DATA_ROOT  # noqa: E402
from hypothesis import given
from hypothesis import strategies as st
from selfsense import SelfsenseError
from selfsense._core import CALIBRATION_MAX_KNOTS, CALIBRATION_MAX_ORDER, CalibrationMap
from selfsense.calibration import (
    Calibration,
    fit,
    fit_exponential,
    fit_monotone,
    fit_polynomial,
    metrics,
    nrmse,
    percent_error,
    phase_lag,
    r_squared,
    rmse,
    select_model,
)
from selfsense.reference import calibrate as ref

DATA = DATA_ROOT / "emco-c80"

# capacitances in farads, displacements in metres: the scaling has to cope with both
C0, C1 = 100e-12, 220e-12


def _quadratic(c):
    u = c / 1e-10
    return 1e-3 * (-2.0 + 1.5 * u + 0.4 * u * u)


def _cap(rng, n=3000):
    return np.sort(rng.uniform(C0, C1, n))


# ---------------------------------------------------------------------------------------
# metrics


def test_metrics_closed_forms():
    y = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    e = y + np.array([0.1, -0.1, 0.1, -0.1, 0.0])
    assert rmse(y, e) == pytest.approx(math.sqrt(0.01 * 4 / 5))
    assert nrmse(y, e) == pytest.approx(math.sqrt(0.01 * 4 / 5) / 4)
    assert percent_error(y, e) == pytest.approx(100 * math.sqrt(0.01 * 4 / 5) / 4)
    assert r_squared(y, e) == pytest.approx(1 - 0.04 / 10)
    assert r_squared(y, y) == 1.0
    m = metrics(y, e)
    assert m["n"] == 5 and m["max_abs_error"] == pytest.approx(0.1)
    # NaN pairs are ignored
    assert rmse(np.r_[y, np.nan], np.r_[e, 1.0]) == pytest.approx(rmse(y, e))
    with pytest.raises(SelfsenseError):
        rmse([1.0], [1.0, 2.0])


@pytest.mark.parametrize("lag", [0.0, 0.0123, -0.037, 0.25])
def test_phase_lag_recovers_a_known_delay_to_sub_sample(lag):
    fs, f = 100.0, 0.5
    t = np.arange(0, 20, 1 / fs)
    truth = np.sin(2 * np.pi * f * t) + 0.3 * np.sin(2 * np.pi * 3 * f * t)
    est = np.sin(2 * np.pi * f * (t - lag)) + 0.3 * np.sin(2 * np.pi * 3 * f * (t - lag))
    pl = phase_lag(est, truth, 1 / fs, f=f)
    assert pl.seconds == pytest.approx(lag, abs=1e-3)  # a tenth of a sample
    assert pl.degrees == pytest.approx(360 * f * lag, abs=0.2)
    assert pl.correlation > 0.99


# ---------------------------------------------------------------------------------------
# known answers


@pytest.mark.parametrize("order", [1, 2, 3, 5])
def test_polynomial_recovered_exactly_without_noise(order):
    rng = np.random.default_rng(order)
    c = _cap(rng)
    coeffs_u = rng.normal(size=order + 1)
    centre, scale = 0.5 * (c.min() + c.max()), 0.5 * (c.max() - c.min())
    d = 1e-3 * np.polynomial.polynomial.polyval((c - centre) / scale, coeffs_u)
    cal = fit_polynomial(c, d, order, robust=None)
    assert cal.params["centre"] == pytest.approx(centre) and cal.params["scale"] == pytest.approx(
        scale
    )
    np.testing.assert_allclose(cal.params["coeffs"], 1e-3 * coeffs_u, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(cal(c), d, rtol=0, atol=1e-15)
    assert cal.metadata["metrics"]["r2"] == pytest.approx(1.0, abs=1e-12)


def test_polynomial_with_noise_within_its_standard_error():
    rng = np.random.default_rng(1)
    c = _cap(rng)
    sigma = 5e-6  # 5 um on a ~2 mm stroke
    d = _quadratic(c) + rng.normal(0, sigma, c.size)
    cal = fit_polynomial(c, d)  # huber by default
    grid = np.linspace(C0, C1, 200)
    assert np.max(np.abs(cal(grid) - _quadratic(grid))) < 1.5e-6  # ~ 4 sigma / sqrt(n/3)
    assert cal.metadata["metrics"]["rmse"] == pytest.approx(sigma, rel=0.05)
    raw = cal.raw_polynomial()
    np.testing.assert_allclose(np.polynomial.polynomial.polyval(grid, raw), cal(grid), rtol=1e-6)


def test_exponential_recovered():
    rng = np.random.default_rng(2)
    c = _cap(rng)
    a, b, k = 1e-3, 2e-5, 3.0e10  # d = a + b exp(k C): the firmware's form in SI
    d = a + b * np.exp(k * c)
    cal = fit_exponential(c, d, robust=None)
    ra, rb, rk = cal.raw_exponential()
    assert (
        ra == pytest.approx(a, rel=1e-6)
        and rb == pytest.approx(b, rel=1e-6)
        and rk == pytest.approx(k, rel=1e-7)
    )
    # with 1 % noise: curve within 0.5 % of the stroke
    dn = d + rng.normal(0, 0.01 * np.ptp(d), c.size)
    cal = fit_exponential(c, dn)
    grid = np.linspace(C0, C1, 200)
    assert np.max(np.abs(cal(grid) - (a + b * np.exp(k * grid)))) < 0.005 * np.ptp(d)
    # a decaying exponential (negative rate) too
    d2 = 2e-3 - 1e-3 * np.exp(-2.0 * (c - C0) / (C1 - C0))
    cal2 = fit_exponential(c, d2, robust=None)
    np.testing.assert_allclose(cal2(c), d2, atol=1e-12)


def test_monotone_fit_is_monotone_and_close():
    rng = np.random.default_rng(3)
    c = _cap(rng, 4000)
    u = (c - C0) / (C1 - C0)
    truth = 1e-3 * np.tanh(4 * (u - 0.4))  # a saturating, HASEL-like curve
    d = truth + rng.normal(0, 2e-5, c.size)
    cal = fit_monotone(c, d, knots=16)
    grid = np.linspace(C0 - 10e-12, C1 + 10e-12, 5000)
    v = cal(grid)
    assert np.all(np.diff(v) >= -1e-18)
    inside = (grid > np.quantile(c, 0.05)) & (grid < np.quantile(c, 0.95))
    gu = (grid[inside] - C0) / (C1 - C0)
    assert np.max(np.abs(v[inside] - 1e-3 * np.tanh(4 * (gu - 0.4)))) < 2e-5
    # decreasing data give a decreasing curve
    cal_dec = fit_monotone(c, -d)
    assert np.all(np.diff(cal_dec(grid)) <= 1e-18) and cal_dec.metadata["increasing"] is False


def test_fit_dispatch_and_bad_forms():
    rng = np.random.default_rng(4)
    c = _cap(rng, 500)
    d = _quadratic(c)
    assert fit(c, d, "poly3").params["coeffs"].__len__() == 4
    assert fit(c, d).form == "polynomial" and len(fit(c, d).params["coeffs"]) == 3
    assert fit(c, d, "exp").form == "exponential"
    assert fit(c, d, "monotone").form == "monotone"
    for bad in ("cubic", "poly9"):
        with pytest.raises(SelfsenseError):
            fit(c, d, bad)
    with pytest.raises(SelfsenseError, match="constant"):
        fit_polynomial(np.ones(10), np.arange(10.0))
    with pytest.raises(SelfsenseError, match="robust"):
        fit_polynomial(c, d, robust="cauchy")
    with pytest.raises(SelfsenseError, match="knots"):
        fit_monotone(c, d, knots=CALIBRATION_MAX_KNOTS + 1)


# ---------------------------------------------------------------------------------------
# robustness


@pytest.mark.parametrize("robust", ["huber", "soft_l1", "bisquare"])
def test_outliers_survived(robust):
    rng = np.random.default_rng(5)
    c = _cap(rng)
    sigma = 5e-6
    d = _quadratic(c) + rng.normal(0, sigma, c.size)
    bad = rng.choice(c.size, size=c.size // 20, replace=False)  # 5 % gross outliers
    d[bad] += rng.choice([-1, 1], bad.size) * rng.uniform(1e-3, 5e-3, bad.size)
    grid = np.linspace(C0, C1, 200)
    plain = fit_polynomial(c, d, robust=None)
    cal = fit_polynomial(c, d, robust=robust)
    err_plain = np.max(np.abs(plain(grid) - _quadratic(grid)))
    err = np.max(np.abs(cal(grid) - _quadratic(grid)))
    tol = {"huber": 8e-6, "soft_l1": 1.2e-5, "bisquare": 3e-6}[robust]
    assert err < tol, (err, err_plain)
    assert err < err_plain / 5
    assert cal.metadata["n_outliers"] >= 0.9 * bad.size
    assert cal.metadata["metrics_inliers"]["rmse"] == pytest.approx(sigma, rel=0.15)
    # the exponential and monotone forms survive them too
    assert np.max(np.abs(fit_exponential(c, d)(grid) - _quadratic(grid))) < 3e-5
    assert np.max(np.abs(fit_monotone(c, d)(grid[5:-5]) - _quadratic(grid[5:-5]))) < 3e-5


def test_nan_rows_dropped_and_counted():
    rng = np.random.default_rng(6)
    c = _cap(rng, 1000)
    d = _quadratic(c) + rng.normal(0, 1e-6, c.size)
    clean = fit_polynomial(c, d)
    c2, d2 = c.copy(), d.copy()
    c2[::37] = np.nan
    d2[5::41] = np.inf
    nbad = int(np.count_nonzero(~(np.isfinite(c2) & np.isfinite(d2))))
    for form in ("poly2", "exponential", "monotone"):
        cal = fit(c2, d2, form)
        assert cal.metadata["n_dropped_nonfinite"] == nbad
        assert cal.metadata["n_points"] == c.size - nbad
    cal = fit_polynomial(c2, d2)
    np.testing.assert_allclose(cal(c), clean(c), atol=2e-7)
    with pytest.raises(SelfsenseError):
        fit_polynomial(np.full(5, np.nan), np.ones(5))


# ---------------------------------------------------------------------------------------
# model selection


def test_select_model_prefers_the_true_form():
    rng = np.random.default_rng(7)
    c = rng.uniform(C0, C1, 3000)  # in acquisition order, not sorted
    d = _quadratic(c) + rng.normal(0, 5e-6, c.size)
    sel = select_model(c, d)
    assert sel.best_form == "poly2", str(sel)
    assert [r["form"] for r in sel.table] == [
        "poly1",
        "poly2",
        "poly3",
        "exponential",
        "monotone",
        "hysteresis",
    ]
    rows = {r["form"]: r for r in sel.table}
    assert rows["poly1"]["cv_rmse"] > 3 * rows["poly2"]["cv_rmse"]
    assert sel.best.metadata["model_selection"]["folds"] == 5
    # form-specific options go only to the forms that take them; names reach the result
    sel_k = select_model(c, d, knots=8, output_name="stroke")
    assert sel_k.best.output_name == "stroke" and sel_k.row("monotone")["n_params"] == 8
    d_exp = 1e-3 + 2e-5 * np.exp(3.0e10 * c) + rng.normal(0, 2e-6, c.size)
    sel = select_model(c, d_exp, forms=("poly1", "poly2", "exponential"))
    assert sel.best_form == "exponential", str(sel)


# ---------------------------------------------------------------------------------------
# the core map == the reference


_f = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@given(
    coeffs=st.lists(_f, min_size=1, max_size=CALIBRATION_MAX_ORDER + 1),
    centre=_f,
    scale=st.floats(1e-6, 1e3),
    xs=st.lists(st.floats(-1e4, 1e4), min_size=1, max_size=20),
)
def test_core_polynomial_equals_reference(coeffs, centre, scale, xs):
    m = CalibrationMap.polynomial(coeffs, centre, scale)
    got = m(np.array(xs))
    want = [ref.polynomial(x, coeffs, centre, scale) for x in xs]
    np.testing.assert_array_equal(got, want)  # same operations, same order: bit-exact
    assert m(xs[0]) == want[0]


@given(
    a=_f,
    b=st.floats(-10, 10),
    c=st.floats(-20, 20),
    centre=_f,
    scale=st.floats(1e-3, 1e3),
    xs=st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=20),
)
def test_core_exponential_equals_reference(a, b, c, centre, scale, xs):
    m = CalibrationMap.exponential(a, b, c, centre, scale)
    params = {"a": a, "b": b, "c": c, "centre": centre, "scale": scale}
    want = np.array([ref.evaluate("exponential", params, x) for x in xs])
    if np.isnan(want).any():  # exp overflowed for a finite input: named, no ±inf returned
        with pytest.raises(SelfsenseError, match=f"x: element {int(np.argmax(np.isnan(want)))} "):
            m(np.array(xs))
        return
    got = m(np.array(xs))
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12 * (1 + abs(a)))


@st.composite
def _knots(draw):
    n = draw(st.integers(2, CALIBRATION_MAX_KNOTS))
    steps = draw(st.lists(st.floats(1e-3, 10), min_size=n, max_size=n))
    x0 = draw(st.floats(-100, 100))
    x = [float(v) for v in np.cumsum(steps) + x0]
    y = draw(st.lists(st.floats(-100, 100), min_size=n, max_size=n))
    return x, y


@given(k=_knots(), xs=st.lists(st.floats(-300, 500), min_size=1, max_size=30))
def test_core_monotone_equals_reference(k, xs):
    x, y = k
    m = CalibrationMap.monotone(x, y)
    np.testing.assert_array_equal(m.params["slopes"], ref.pchip_slopes(x, y))
    np.testing.assert_array_equal(m(np.array(xs)), [ref.monotone(v, x, y) for v in xs])


def test_reference_pchip_matches_scipy():
    scipy_interp = pytest.importorskip("scipy.interpolate")
    rng = np.random.default_rng(8)
    for n in (2, 3, 5, 17, 32):
        x = np.cumsum(rng.uniform(0.1, 2, n))
        y = rng.normal(size=n)
        if n > 3:
            y = np.cumsum(np.abs(y))
        p = scipy_interp.PchipInterpolator(x, y)
        np.testing.assert_allclose(
            ref.pchip_slopes(list(x), list(y)), p.derivative()(x), rtol=1e-12, atol=1e-12
        )
        g = np.linspace(x[0], x[-1], 101)
        np.testing.assert_allclose(
            [ref.monotone(v, list(x), list(y)) for v in g], p(g), rtol=1e-12, atol=1e-12
        )


def test_core_map_nan_in_nan_out_and_shapes():
    for m in (
        CalibrationMap.polynomial([1.0, 2.0]),
        CalibrationMap.exponential(0, 1, 1),
        CalibrationMap.monotone([0.0, 1.0, 2.0], [0.0, 1.0, 4.0]),
    ):
        assert math.isnan(m(math.nan))
        out = m(np.zeros((2, 3)))
        assert out.shape == (2, 3) and out.dtype == np.float64
        assert m([1.0, 2.0]).shape == (2,)
        assert isinstance(m(1), float)


@pytest.mark.parametrize(
    "build, match",
    [
        (lambda: CalibrationMap.polynomial([]), "coeffs"),
        (lambda: CalibrationMap.polynomial([0.0] * (CALIBRATION_MAX_ORDER + 2)), "coeffs"),
        (lambda: CalibrationMap.polynomial([1.0, math.nan]), "coeffs"),
        (lambda: CalibrationMap.polynomial([1.0], 0.0, 0.0), "scale"),
        (lambda: CalibrationMap.polynomial([1.0], math.inf, 1.0), "centre"),
        (lambda: CalibrationMap.exponential(0.0, 1.0, math.inf), "a, b, c"),
        (lambda: CalibrationMap.exponential(0.0, 1.0, 1.0, 0.0, -1.0), "scale"),
        (lambda: CalibrationMap.monotone([0.0], [1.0]), "x"),
        (lambda: CalibrationMap.monotone([0.0, 0.0], [1.0, 2.0]), "strictly increasing"),
        (lambda: CalibrationMap.monotone([0.0, 1.0], [1.0]), "y"),
        (
            lambda: CalibrationMap.monotone(
                list(range(CALIBRATION_MAX_KNOTS + 1)), [0.0] * (CALIBRATION_MAX_KNOTS + 1)
            ),
            "x",
        ),
        (lambda: CalibrationMap.monotone([0.0, 1.0], [1.0, 2.0], [0.0]), "slopes"),
    ],
)
def test_core_map_rejects_bad_parameters(build, match):
    with pytest.raises(SelfsenseError, match=match):
        build()


@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
)
def test_core_map_never_panics(vals, centre, scale):
    for build in (
        lambda: CalibrationMap.polynomial(vals, centre, scale),
        lambda: CalibrationMap.monotone(vals, vals[::-1]),
        lambda: CalibrationMap.exponential(*(vals + [0.0, 0.0, 0.0])[:3], centre, scale),
    ):
        try:
            m = build()
        except SelfsenseError:
            continue
        x = np.array(vals + [centre, scale])
        try:
            y = m(x)
        except SelfsenseError as e:  # a finite input whose value overflows, named
            assert "is finite but its result overflows" in str(e), e
            continue
        assert not np.isinf(y[np.isfinite(x)]).any(), y  # finite in: finite out, or the error


# ---------------------------------------------------------------------------------------
# serialisation and firmware export


def _three_calibrations():
    rng = np.random.default_rng(9)
    c = _cap(rng, 2000)
    d = _quadratic(c) + rng.normal(0, 2e-6, c.size)
    return [fit_polynomial(c, d, 3), fit_exponential(c, d), fit_monotone(c, d)], c


def test_json_round_trip_is_exact_and_strict(tmp_path):
    cals, c = _three_calibrations()
    for cal in cals:
        cal.metadata["note"] = math.nan  # NaN must become null, not a bare NaN token
        text = cal.to_json(tmp_path / f"{cal.form}.json")
        json.loads(text, parse_constant=lambda s: pytest.fail(f"non-strict JSON constant {s}"))
        back = Calibration.from_json(text)
        again = Calibration.from_json(str(tmp_path / f"{cal.form}.json"))
        for b in (back, again):
            assert b.form == cal.form and b.params == cal.params
            assert (b.input_name, b.input_unit, b.output_name, b.output_unit) == (
                "capacitance",
                "F",
                "displacement",
                "m",
            )
            np.testing.assert_array_equal(b(c), cal(c))
            assert b.metadata["n_points"] == cal.metadata["n_points"]
            assert b.metadata["note"] is None
    with pytest.raises(SelfsenseError, match="format"):
        Calibration.from_json('{"form": "polynomial"}')


def test_pickle_round_trip():
    import pickle

    cals, c = _three_calibrations()
    for cal in cals:
        back = pickle.loads(pickle.dumps(cal))
        assert back == cal
        np.testing.assert_array_equal(back(c), cal(c))


def test_names_and_units_are_kept():
    rng = np.random.default_rng(10)
    c = _cap(rng, 200)
    cal = fit_polynomial(
        c,
        _quadratic(c),
        input_name="DFT output",
        input_unit="a.u.",
        output_name="strain",
        output_unit="1",
    )
    d = json.loads(cal.to_json())
    assert d["input"] == {"name": "DFT output", "unit": "a.u."} and d["output"] == {
        "name": "strain",
        "unit": "1",
    }
    assert "strain [1] <- DFT output [a.u.]" in repr(cal)


CC = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc") or shutil.which("clang")


@pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc or clang) on PATH")
@pytest.mark.parametrize("ctype", ["double", "float"])
def test_c_header_compiles_and_matches(tmp_path, ctype):
    cals, c = _three_calibrations()
    probe = np.concatenate([np.linspace(C0 - 20e-12, C1 + 20e-12, 57), c[::97]])
    lines = ["#include <stdio.h>"]
    for k, cal in enumerate(cals):
        (tmp_path / f"cal{k}.h").write_text(cal.to_c_header(f"cal{k}", ctype=ctype))
        lines.append(f'#include "cal{k}.h"')
    lines.append("int main(void) {")
    lines.append(
        f"    static const double xs[{probe.size}] = {{{', '.join(repr(float(v)) for v in probe)}}};"
    )
    lines.append(f"    for (int i = 0; i < {probe.size}; ++i) {{")
    for k in range(len(cals)):
        lines.append(f'        printf("%.17g\\n", (double)cal{k}(({ctype})xs[i]));')
    lines += ["    }", "    return 0;", "}"]
    src = tmp_path / "main.c"
    src.write_text("\n".join(lines) + "\n")
    exe = tmp_path / "main"
    subprocess.run(
        [CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(exe), str(src), "-lm"],
        check=True,
        capture_output=True,
    )
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    got = np.array(out, dtype=float).reshape(probe.size, len(cals))
    for k, cal in enumerate(cals):
        want = cal(probe)
        if ctype == "double":
            np.testing.assert_allclose(got[:, k], want, rtol=1e-13, atol=1e-18, err_msg=cal.form)
        else:  # float arithmetic: within float rounding of the stroke
            np.testing.assert_allclose(
                got[:, k], want, rtol=0, atol=1e-5 * np.ptp(want), err_msg=cal.form
            )


def test_c_header_rejects_bad_names():
    cals, _ = _three_calibrations()
    with pytest.raises(SelfsenseError, match="identifier"):
        cals[0].to_c_header("2bad")
    with pytest.raises(SelfsenseError, match="ctype"):
        cals[0].to_c_header("ok", ctype="long double")


# ---------------------------------------------------------------------------------------
# the real recordings


def _real_loads():
    if not DATA.is_dir():
        return []
    from selfsense.io.tables import emco_c80_loads

    return emco_c80_loads(DATA)


@pytest.mark.skipif(
    not DATA.is_dir(),
    reason=f"real recordings not found at {DATA} (set SELFSENSE_DATA to the folder of the shared data)",
)
@pytest.mark.parametrize("load", _real_loads() or ["absent"])
def test_real_recordings_align_and_fit(load, capsys):
    from selfsense.align import align, pair, refine_lag
    from selfsense.io.tables import load_emco_c80

    cap, las = load_emco_c80(DATA, load)
    al = align(cap, las)
    m_corr = metrics(
        *(lambda q: (q.y, fit_polynomial(q.x, q.y, 2, robust=None, input_unit="a.u.")(q.x)))(
            pair(cap, las, al)
        )
    )
    al = refine_lag(cap, las, al)
    assert abs(al.lag - al.correlation_lag) < 0.3  # a refinement, not a new answer
    p = pair(cap, las, al)
    poly2 = fit_polynomial(
        p.x, p.y, 2, robust=None, input_unit="a.u."
    )  # the paper's naive fit, after our alignment
    sel = select_model(p.x, p.y, input_unit="a.u.")
    best = sel.best
    mb = metrics(p.y, best.predict(p.x))
    m2 = metrics(p.y, poly2(p.x))
    with capsys.disabled():
        print(
            f"\n[{load}] {al} (correlation lag {al.correlation_lag:+.4f} s)\n    points used {mb['n']} (dropped {p.n_dropped}); "
            f"poly2 R2 {m2['r2']:.4f} RMSE {m2['rmse'] * 1e3:.4f} mm; best {sel.best_form} R2 {mb['r2']:.4f} "
            f"RMSE {mb['rmse'] * 1e3:.4f} mm NRMSE {mb['nrmse']:.4f}, residual sd {mb['residual_std'] * 1e3:.4f} mm"
        )
    assert not al.ambiguous and al.sign == 1
    assert mb["n"] > 7000
    assert mb["r2"] >= 0.97
    assert m2["r2"] >= 0.97  # the naive 2nd-order fit: 0.97-0.99 per the data README
    assert m2["r2"] >= m_corr["r2"] - 1e-9  # refining the lag by the fit never makes it worse
    assert mb["nrmse"] < 0.06
    # held out (blocked folds, every point): what a new recording of the same set-up would see
    assert sel.row()["r2_heldout"] >= 0.98 and sel.row()["r2_heldout"] <= mb["r2"] + 1e-3


# ---------------------------------------------------------------------------------------
# documentation: every parameter of every public function is documented (numpydoc)


@pytest.mark.parametrize(
    "modname", ["selfsense.calibration", "selfsense.align", "selfsense.io.tables"]
)
def test_every_public_parameter_is_documented(modname):
    import importlib
    import inspect

    mod = importlib.import_module(modname)
    missing = []
    for name in mod.__all__:
        obj = getattr(mod, name)
        targets = [(name, obj)]
        if inspect.isclass(obj):
            targets = [(name, obj)] + [
                (f"{name}.{m}", f)
                for m, f in vars(obj).items()
                if not m.startswith("_") and inspect.isfunction(f)
            ]
        for qual, f in targets:
            doc = inspect.getdoc(f) or ""
            if not doc:
                missing.append(f"{qual}: no docstring")
                continue
            if inspect.isclass(f) and not hasattr(f, "__dataclass_fields__"):
                continue
            try:
                sig = inspect.signature(f)
            except (TypeError, ValueError):
                continue
            for p in sig.parameters.values():
                if p.name in ("self", "cls") or p.kind is p.VAR_KEYWORD and p.name in doc:
                    continue
                if p.name not in doc:
                    missing.append(f"{qual}({p.name})")
    assert not missing, missing
