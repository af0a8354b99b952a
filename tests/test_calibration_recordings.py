"""Calibration from recordings as the field's files come: readers (layouts, sentinels,
terminator rows, NaN rows, duplicate stamps, .xlsx), units carried and checked, held-out
scores on the same points, monotone knots over the range, the hysteresis form, alignment
that refuses, the verdict, and another day's evaluation and re-zero. Every file is built
in the test."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from _data import DATA_ROOT
from selfsense.align import AlignmentError, align, pair
from selfsense.calibration import (
    Calibration,
    apply_to_estimates,
    check_unit,
    evaluate,
    fit_hysteresis,
    fit_monotone,
    fit_polynomial,
    out_of_range,
    rezero,
    select_model,
)
from selfsense.cli import main
from selfsense.errors import ParameterError
from selfsense.io import Recording, RecordingError
from selfsense.io.tables import read_table


def _drive(t, t_on=10.0, period=10.0):
    """Displacement shape in [0, 1]: at rest until ``t_on``, then a raised cosine."""
    return np.where(t > t_on, 0.5 - 0.5 * np.cos(2 * np.pi * (t - t_on) / period), 0.0)


def _pair_files(tmp_path, *, lag=4.0, stroke_mm=3.0, offset_mm=0.0, seed=3, duration=90.0):
    """A board file (value, time; irregular ~50 Hz, ``lag`` s ahead) and a laser file (value,
    time at 100 Hz, mm) of the same motion; returns their paths."""
    rng = np.random.default_rng(seed)
    t_las = np.arange(0, duration, 0.01)
    x_mm = stroke_mm * _drive(t_las) + offset_mm + rng.normal(0, 2e-3, t_las.size)
    t_cap = np.sort(rng.uniform(lag + 1.0, duration + lag - 1.0, int(50 * duration)))
    cap = 200.0 + 80.0 * _drive(t_cap - lag) ** 0.8 + rng.normal(0, 0.2, t_cap.size)
    cp, lp = tmp_path / f"cap{seed}.csv", tmp_path / f"las{seed}.csv"
    np.savetxt(cp, np.c_[cap, t_cap], delimiter=",")
    np.savetxt(lp, np.c_[x_mm, t_las], delimiter=",")
    return cp, lp, (t_las, x_mm)


def _json(text: str) -> dict:
    return json.loads(text[text.index("{") :])


# ---------------------------------------------------------------------------------------
# readers


def test_value_time_and_time_mm_volts_layouts_are_recognised(tmp_path):
    t = np.arange(0, 5, 0.01)
    v = np.sin(t)
    np.savetxt(tmp_path / "a.csv", np.c_[v, t], delimiter=",")
    rec, rep = read_table(tmp_path / "a.csv")
    assert (rep.layout, rep.value_col, rep.time_col, rep.recognised) == ("value,time", 0, 1, True)
    np.testing.assert_allclose(rec.x, v)
    # the Trek laser layout: time, mm, V; a repeated stamp at the start; a t,0,0 terminator
    rows = np.c_[t, 1.0 + v, 3.0 + t]
    rows = np.vstack([rows[:1], rows, [[5.0, 0.0, 0.0]]])
    np.savetxt(tmp_path / "b.csv", rows, delimiter=",")
    rec, rep = read_table(tmp_path / "b.csv", scale=1e-3)
    assert (rep.layout, rep.value_col, rep.time_col) == ("time,value,volts", 1, 0)
    assert rep.n_terminator == 1 and rep.n_duplicate_time == 1 and rep.n_kept == t.size
    np.testing.assert_allclose(rec.x, (1.0 + v) * 1e-3)  # not the time, not the volts
    assert "1 terminator rows" in rep.describe() and "1 duplicate time stamps" in rep.describe()


def test_keyence_export_sentinels_and_nan_rows_dropped_and_counted(tmp_path):
    vals = np.round(np.sin(np.arange(300) / 20.0), 3)
    lines = [
        f"{h},,{v:.3f}" for h, v in zip(["300", "", "01:Graph01", "mm"], vals[:4], strict=True)
    ]
    for i, v in enumerate(vals[4:], start=4):
        if i in (50, 51, 52, 200, 201):
            lines.append(",,-999.999" if i < 100 else ",,999.999")
        elif i == 120:
            lines.append(",,")  # an empty row
        else:
            lines.append(f",,{v:.3f}")
    (tmp_path / "k.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=r"k\.csv.*rate"):
        read_table(tmp_path / "k.csv")
    rec, rep = read_table(tmp_path / "k.csv", rate=100.0)
    assert rep.layout == "keyence" and rep.time_col is None and rep.value_col == 2
    assert rep.n_sentinel == 5 and rep.n_nonnumeric == 1 and rep.n_kept == 294
    assert np.max(np.abs(rec.x)) <= 1.0
    # times from the rate, the gaps where the codes were
    assert rec.t[1] - rec.t[0] == pytest.approx(0.01)
    assert rec.t[np.searchsorted(rec.t, 0.5)] == pytest.approx(0.53)


def _xlsx(path, rows):
    cells = []
    for i, r in enumerate(rows, start=1):
        cs = "".join(
            f'<c r="{"AB"[j]}{i}" t="s"><v>{v}</v></c>'
            if isinstance(v, str)
            else f'<c r="{"AB"[j]}{i}"><v>{v!r}</v></c>'
            for j, v in enumerate(r)
        )
        cells.append(f'<row r="{i}">{cs}</row>')
    ns = 'xmlns="http://schemas.openxmlformats.org/spreadsheetml/2006/main"'
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("xl/sharedStrings.xml", f"<sst {ns}><si><t>time</t></si><si><t>C</t></si></sst>")
        z.writestr(
            "xl/worksheets/sheet1.xml",
            f"<worksheet {ns}><sheetData>{''.join(cells)}</sheetData></worksheet>",
        )


def test_excel_sheet_time_value_read_without_a_dependency(tmp_path):
    t = np.arange(0, 3, 0.015)
    v = 0.3 + 0.1 * np.sin(t)
    rows = [["0", "1"]] + [[float(a), float(b)] for a, b in zip(t, v, strict=True)]
    # header cells are shared-string indices 0 and 1 ("time", "C")
    rows[0] = ["0", "1"]
    _xlsx(tmp_path / "c.xlsx", rows)
    rec, rep = read_table(tmp_path / "c.xlsx")
    assert rep.layout == "time,value" and rep.header_rows == 1 and rep.n_kept == t.size
    np.testing.assert_allclose(rec.x, v)
    np.testing.assert_allclose(rec.t, t)
    (tmp_path / "bad.xlsx").write_text("not a zip")
    with pytest.raises(RecordingError, match=r"bad\.xlsx.*Excel"):
        read_table(tmp_path / "bad.xlsx")


def test_columns_given_override_and_are_checked(tmp_path):
    t = np.arange(0, 5, 0.01)
    np.savetxt(tmp_path / "a.csv", np.c_[t, 2 * t + 1, np.cos(t)], delimiter=",")
    rec, rep = read_table(tmp_path / "a.csv", columns=(2, 0))
    assert rep.layout == "columns" and not rep.recognised
    np.testing.assert_allclose(rec.x, np.cos(t))
    with pytest.raises(RecordingError, match=r"a\.csv: the value column 5 is beyond"):
        read_table(tmp_path / "a.csv", columns=(5, 0))
    with pytest.raises(RecordingError, match="layout"):
        read_table(tmp_path / "a.csv", layout="sideways")


def test_cli_reads_a_time_mm_volts_laser_and_prints_the_layout(tmp_path, capsys):
    cp, lp, (t, x_mm) = _pair_files(tmp_path)
    rows = np.c_[t, x_mm, 5 * np.abs(np.sin(t))]
    np.savetxt(lp, np.vstack([rows, [[t[-1] + 0.01, 0.0, 0.0]]]), delimiter=",")
    rc = main(
        ["calibrate", str(cp), str(lp), "-o", str(tmp_path / "c.json"), "--plot", "", "--json", "-"]
    )
    assert rc == 0
    cap = capsys.readouterr()
    assert "layout time,value,volts (recognised; value col 1, time col 0)" in cap.err
    assert "1 terminator rows" in cap.err
    res = _json(cap.out)
    assert res["points"] > 3000 and res["r2_heldout"] > 0.99 and abs(res["lag_s"] - 4.0) < 0.05


# ---------------------------------------------------------------------------------------
# units


def test_unit_is_carried_converted_and_arbitrary_refused(tmp_path, capsys):
    rng = np.random.default_rng(0)
    c_pf = np.linspace(100, 300, 400)
    y = 1e-3 * ((c_pf - 100) / 200) ** 1.5 + rng.normal(0, 1e-6, c_pf.size)
    cal = fit_polynomial(c_pf, y, 3, input_unit="pF")
    in_f = check_unit(cal, "F")
    assert in_f.input_unit == "F"
    np.testing.assert_allclose(in_f(c_pf * 1e-12), cal(c_pf), rtol=1e-9, atol=1e-12)
    assert in_f.metadata["input_range"] == pytest.approx([100e-12, 300e-12])
    mono = fit_monotone(c_pf, y, input_unit="pF")
    np.testing.assert_allclose(check_unit(mono, "F")(c_pf * 1e-12), mono(c_pf), atol=1e-12)
    arb = fit_polynomial(c_pf, y, 2, input_unit="arbitrary")
    with pytest.raises(ParameterError, match="'arbitrary' and the capacitance is in 'F'"):
        check_unit(arb, "F")
    # out of range: a mask, and the estimate-side warning with the count
    assert out_of_range(in_f, [50e-12, 150e-12, 400e-12, np.nan]).tolist() == [
        True,
        False,
        True,
        True,
    ]
    cols = {"ca": np.array([90e-12, 150e-12, 350e-12]), "x": np.zeros(3)}
    warn = apply_to_estimates(cal, cols)
    assert cols["x_out_of_range"].tolist() == [True, False, True]
    assert warn is not None and warn.startswith("2 of 3 windows have Ca outside")


def test_cli_cap_unit_is_stored_in_the_map(tmp_path, capsys):
    cp, lp, _ = _pair_files(tmp_path)
    out = tmp_path / "c.json"
    assert main(["calibrate", str(cp), str(lp), "-o", str(out), "--plot", "", "--quiet"]) == 0
    d = json.loads(out.read_text())
    assert d["input"]["unit"] == "arbitrary"  # a board's DFT output is not farads
    assert (
        main(
            [
                "calibrate",
                str(cp),
                str(lp),
                "-o",
                str(out),
                "--plot",
                "",
                "--quiet",
                "--cap-unit",
                "pF",
            ]
        )
        == 0
    )
    d = json.loads(out.read_text())
    assert d["input"]["unit"] == "pF" and d["metadata"]["scores"]["input_unit"] == "pF"


# ---------------------------------------------------------------------------------------
# honest scores and selection


def test_every_form_is_scored_on_the_same_heldout_points_all_counted():
    rng = np.random.default_rng(1)
    x = np.linspace(0, 1, 1000)
    y = 2 * x + 1 + rng.normal(0, 0.01, x.size)
    y[::97] += 5.0  # outliers: counted in every form's score, not dropped per form
    sel = select_model(x, y, ["poly1", "poly2", "monotone"])
    for r in sel.table:
        assert r["failed_folds"] == 0 and np.isfinite(r["r2_heldout"])
    # the mean squared held-out error includes the outliers: about 11 * 25 / 1000
    row = sel.row("poly1")
    rmse_all = np.sqrt(np.mean((sel.heldout - y) ** 2)) if sel.best_form == "poly1" else None
    assert row["nrmse_heldout"] * np.ptp(y) == pytest.approx(np.sqrt(11 * 25 / 1000), rel=0.1)
    # a linear truth: the one-standard-error rule keeps the simplest form
    assert sel.best_form == "poly1", str(sel)
    assert rmse_all == pytest.approx(row["nrmse_heldout"] * np.ptp(y), rel=1e-9)
    with pytest.raises(ParameterError, match="inlier_rmse"):
        select_model(x, y, score="inlier_rmse")


def test_one_standard_error_rule_prefers_the_simpler_of_near_ties():
    rng = np.random.default_rng(2)
    x = rng.uniform(-1, 1, 2000)  # every block spans the range
    y = x + 0.003 * x**2 + rng.normal(0, 0.05, x.size)  # the curvature is below the noise
    sel = select_model(x, y, ["poly1", "poly2", "poly3"])
    assert sel.best_form == "poly1", str(sel)
    y2 = x + 0.5 * x**2 + rng.normal(0, 0.05, x.size)  # now clearly curved
    assert select_model(x, y2, ["poly1", "poly2", "poly3"]).best_form == "poly2"


# ---------------------------------------------------------------------------------------
# forms


def test_monotone_knots_span_the_range_and_robust_loss_resists_outliers():
    rng = np.random.default_rng(4)
    x = np.sort(rng.uniform(0, 1, 3000))
    truth = np.tanh(3 * x)
    y = truth + rng.normal(0, 0.01, x.size)
    cal = fit_monotone(x, y)
    k = cal.params["x"]
    assert k[0] == x.min() and k[-1] == x.max()  # nothing is extrapolated in-sample
    assert np.max(np.abs(cal(x) - truth)) < 0.03
    bad = y.copy()
    bad[rng.choice(x.size, 150, replace=False)] += 2.0  # 5 % gross outliers, one side
    plain = fit_monotone(x, bad, robust=None)
    robust = fit_monotone(x, bad, robust="huber")
    err_plain = np.sqrt(np.mean((plain(x) - truth) ** 2))
    err_robust = np.sqrt(np.mean((robust(x) - truth) ** 2))
    assert err_plain > 0.08 and err_robust < 0.25 * err_plain, (err_plain, err_robust)


def test_hysteresis_form_wins_on_a_direction_dependent_relation():
    t = np.arange(0, 200, 0.02)
    c = 0.5 - 0.5 * np.cos(2 * np.pi * t / 10)  # input, in [0, 1]
    rising = np.gradient(c) > 0
    rng = np.random.default_rng(5)
    y = c**1.3 + np.where(rising, -0.05, 0.05) * np.sin(np.pi * c) + rng.normal(0, 0.003, t.size)
    sel = select_model(c, y, ["poly2", "poly4", "monotone", "hysteresis"])
    assert sel.best_form == "hysteresis", str(sel)
    assert sel.row("hysteresis")["r2_heldout"] > 0.995 > sel.row("monotone")["r2_heldout"]
    cal = fit_hysteresis(c, y)
    # point by point (the core) it gives the mid-line; on the series both branches
    mid = cal(c)
    assert np.sqrt(np.mean((cal.predict(c) - y) ** 2)) < 0.5 * np.sqrt(np.mean((mid - y) ** 2))
    back = Calibration.from_json(cal.to_json())
    np.testing.assert_array_equal(back.predict(c), cal.predict(c))
    with pytest.raises(Exception, match="history"):
        cal.to_c_header()


# ---------------------------------------------------------------------------------------
# alignment that refuses


def _streams(lag=4.0, seed=6):
    rng = np.random.default_rng(seed)
    tl = np.arange(0, 90, 0.01)
    tc = np.sort(rng.uniform(lag + 1, 89 + lag, 4500))
    las = Recording.series(tl, 3e-3 * _drive(tl) + rng.normal(0, 2e-6, tl.size), name="x")
    cap = Recording.series(
        tc, 200 + 80 * _drive(tc - lag) ** 0.8 + rng.normal(0, 0.2, tc.size), name="c"
    )
    return cap, las


def test_sentinels_left_in_do_not_pull_the_lag():
    cap, las = _streams()
    x = las.x.copy()
    x[[1000, 2500, 4000, 6000, 8000]] = -999.999e-3  # a Keyence's out-of-range codes, unread
    raw = Recording.series(las.t, x, name="x")
    al = align(cap, raw)
    assert al.lag == pytest.approx(4.0, abs=0.03) and al.sign == 1


def test_a_window_excluding_the_true_lag_is_refused_naming_both_lags():
    cap, las = _streams()  # true lag +4 s, a 10 s period: a copy of the peak at -6 s
    with pytest.raises(AlignmentError) as ei:
        align(cap, las, window=(-9.0, -3.0))
    msg = str(ei.value)
    assert "the correlation lag -5.98" in msg and "the onset lag +3.7" in msg, msg
    al = ei.value.alignment
    assert al is not None and al.window_excludes_peak
    assert any("excludes the correlation peak at +3.99" in w for w in al.warnings), al.warnings
    flagged = align(cap, las, window=(-9.0, -3.0), on_ambiguous="flag")
    assert flagged.ambiguous and flagged.confidence == "none"
    # the whole range: the onset and the correlation agree
    ok = align(cap, las)
    assert ok.lag == pytest.approx(4.0, abs=0.03) and ok.confidence in ("high", "medium")


def test_cli_wrong_lag_window_exit_1_and_force_warns(tmp_path, capsys):
    cp, lp, _ = _pair_files(tmp_path)
    out = tmp_path / "c.json"
    base = ["calibrate", str(cp), str(lp), "-o", str(out), "--plot", "", "--window=-9,-3"]
    assert main(base) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("selfsense calibrate: refused:") and not out.exists()
    assert main([*base, "--force", "--json", "-"]) in (0, 1)
    res = _json(capsys.readouterr().out)
    assert any("ambiguous" in w for w in res["warnings"]) and res["alignment_confidence"] == "none"


# ---------------------------------------------------------------------------------------
# the verdict


def test_motionless_recording_is_refused_with_a_reason_and_forced_map_marked(tmp_path, capsys):
    cp, lp, _ = _pair_files(tmp_path, stroke_mm=0.0)  # the laser sees noise only
    out = tmp_path / "c.json"
    base = ["calibrate", str(cp), str(lp), "-o", str(out), "--plot", "", "--max-lag", "10"]
    rc = main(base)
    err = capsys.readouterr().err
    assert rc == 1 and not out.exists() and "refused: too little motion" in err
    rng = np.random.default_rng(0)
    t = np.arange(0, 60, 0.01)
    # a moving laser, but the capacitance sticks half-way through: held-out R² collapses
    x_mm = 2.0 * _drive(t) + rng.normal(0, 2e-3, t.size)
    tc = np.arange(0.5, 59.5, 0.02)
    cap = np.where(tc < 35.0, 200.0 + 30.0 * _drive(tc), 215.0) + rng.normal(0, 0.2, tc.size)
    np.savetxt(cp, np.c_[cap, tc], delimiter=",")
    np.savetxt(lp, np.c_[x_mm, t], delimiter=",")
    rc = main([*base, "--window=-1,1", "--json", "-"])
    cap_ = capsys.readouterr()
    assert rc == 1 and "held-out R²" in cap_.err and not out.exists()
    assert main([*base, "--window=-1,1", "--force", "--quiet"]) == 0
    d = json.loads(out.read_text())
    assert d["metadata"]["forced"] is True and d["metadata"]["scores"]["verdict"] == "forced"


# ---------------------------------------------------------------------------------------
# another day


def test_day_to_day_offset_evaluated_then_rezeroed(tmp_path, capsys):
    cp1, lp1, _ = _pair_files(tmp_path, seed=3)
    cp2, lp2, _ = _pair_files(tmp_path, seed=4, lag=6.0, offset_mm=0.4)
    m1 = tmp_path / "day1.json"
    assert main(["calibrate", str(cp1), str(lp1), "-o", str(m1), "--plot", "", "--quiet"]) == 0
    m2 = tmp_path / "day2.json"
    rc = main(
        [
            "calibrate",
            str(cp2),
            str(lp2),
            "--evaluate",
            str(m1),
            "--rezero",
            "offset",
            "-o",
            str(m2),
            "--plot",
            str(tmp_path / "e.png"),
            "--json",
            "-",
        ]
    )
    assert rc == 0
    res = _json(capsys.readouterr().out)
    assert res["r2_heldout"] < 0.9  # 0.4 mm off on a 3 mm stroke
    assert res["offset"] == pytest.approx(0.4e-3, abs=0.02e-3)
    assert res["r2_rezeroed_heldout"] > 0.99
    cal2 = Calibration.from_json(m2.read_text())
    assert cal2.metadata["rezero"]["offset"] == pytest.approx(res["offset"])
    assert (tmp_path / "e.png").stat().st_size > 10_000
    # the API: same numbers
    cap2, _ = read_table(cp2)
    las2, _ = read_table(lp2, scale=1e-3)
    cal1 = Calibration.from_json(m1.read_text())
    p = pair(cap2, las2, align(cap2, las2), apply_sign=True)
    assert evaluate(cal1, p.x, p.y)["offset"] == pytest.approx(0.4e-3, abs=0.02e-3)
    rz = rezero(cal1, p.x, p.y, gain=True)
    assert rz.gain == pytest.approx(1.0, abs=0.02) and rz.after_heldout["r2"] > 0.99


def test_evaluate_refuses_a_map_of_another_unit(tmp_path, capsys):
    cp, lp, _ = _pair_files(tmp_path)
    m = tmp_path / "m.json"
    cal = fit_polynomial(
        np.linspace(150, 300, 50), np.linspace(0, 3e-3, 50), 1, input_unit="arbitrary"
    )
    cal.to_json(str(m))
    rc = main(
        ["calibrate", str(cp), str(lp), "--evaluate", str(m), "--cap-unit", "pF", "--plot", ""]
    )
    assert rc == 2 and "'arbitrary'" in capsys.readouterr().err


def test_estimate_refuses_an_arbitrary_unit_map_naming_it(tmp_path, capsys):
    from selfsense import Board
    from selfsense.board import as_json

    rec = Recording(
        {"codes": np.zeros((4000, 2), np.int16)},
        {"codes": "code"},
        {"board": as_json(Board.seed())},
    )
    src = rec.save(tmp_path / "in.npz")
    m = tmp_path / "arb.json"
    c, d = np.linspace(150, 300, 50), np.linspace(0, 3e-3, 50)
    fit_polynomial(c, d, 1, input_unit="arbitrary").to_json(str(m))
    assert main(["estimate", str(src), "--calibration", str(m)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "its input unit is 'arbitrary'" in err[0]
    # DFT counts stored as farads (what an older calibrate wrote) are refused on load
    with pytest.raises(ParameterError, match=r"input_unit = 'F', but the input range \[150, 300\]"):
        fit_polynomial(c, d, 1)
    with pytest.raises(ParameterError, match="above 1 F"):
        fit_monotone(c, d, input_unit="F")


# ---------------------------------------------------------------------------------------
# the authors' files, when present (not in the repository)

LAYOUTS = DATA_ROOT / "authors-layouts" if (DATA_ROOT / "authors-layouts").is_dir() else None


@pytest.mark.skipif(LAYOUTS is None, reason="the authors' layout files are not available")
@pytest.mark.slow
def test_authors_layouts_calibrate_as_the_files_are(tmp_path, capsys):
    assert LAYOUTS is not None
    out = tmp_path / "t.json"
    trek = [str(LAYOUTS / "trek_dft_33g.csv"), str(LAYOUTS / "trek_laser_33g.csv")]
    assert main(["calibrate", *trek, "-o", str(out), "--plot", "", "--json", "-"]) == 0
    cap = capsys.readouterr()
    res = _json(cap.out)
    assert "layout time,value,volts" in cap.err and "1 terminator rows" in cap.err
    assert res["r2_heldout"] >= 0.99 and 3.0 < res["lag_s"] < 3.4
    key = [str(LAYOUTS / "trek_cap_test1.xlsx"), str(LAYOUTS / "keyence_laser_test1.csv")]
    rc = main(["calibrate", *key, "-o", str(out), "--plot", "", "--json", "-"])
    cap = capsys.readouterr()
    assert "53 out-of-range codes" in cap.err and "100 Hz assumed" in cap.err
    res = _json(cap.out)
    assert -1.6 < res["lag_s"] < -0.9 and np.isfinite(res["r2_heldout"])
    # one step up and down of a creeping actuator: refused on held-out R², with the reason
    assert rc == 1 and "held-out R²" in cap.err


def test_semicolon_tab_and_decimal_comma_tables_are_read(tmp_path):
    t = np.arange(0, 2, 0.01)
    v = np.round(np.cos(t), 4)
    (tmp_path / "s.csv").write_text(
        "Zeit;Weg\n"
        + "".join(f"{a:.2f};{b:.4f}\n".replace(".", ",") for a, b in zip(t, v, strict=True))
    )
    rec, rep = read_table(tmp_path / "s.csv")
    assert rep.layout == "time,value" and rep.header_rows == 1
    np.testing.assert_allclose(rec.x, v)
    (tmp_path / "t.txt").write_text("".join(f"{b}\t{a}\n" for a, b in zip(t, v, strict=True)))
    rec, rep = read_table(tmp_path / "t.txt")
    assert rep.layout == "value,time"
    np.testing.assert_allclose(rec.t, t)
