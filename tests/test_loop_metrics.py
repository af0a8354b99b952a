"""The closed-loop metrics against python-control's ``step_info`` (the field's reference
definitions) on the same responses, every step of a staircase reported, and the
``control`` command's table, JSON and plot switch."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from selfsense.cli import main
from selfsense.control import ClosedLoop, LoopConfig, step_info, steps
from selfsense.control.experiment import (
    LEVELS,
    PAPER,
    paper_comparison,
    ramp_metrics,
    sine_metrics,
    step_metrics,
    step_table,
    triangle,
)
from selfsense.control.loop import LoopResult

control = pytest.importorskip("control")


def reference_info(t, y, start, end):
    """python-control's step_info on the response relative to the step's start, the
    target as the final value (the definitions StepInfo documents)."""
    return control.step_info(y - start, t - t[0], yfinal=end - start)


def responses(dt):
    """(name, t, y, start, end): first-order rise, underdamped fall, a non-minimum-phase
    rise with an initial dip, and a rise that overshoots and settles with an offset."""
    t = np.arange(0.0, 3.0, dt)
    w = 2 * np.pi * 2
    yield "first order", t, 4 + 12 * (1 - np.exp(-t / 0.1)), 4.0, 16.0
    yield "underdamped fall", t, 16 - 12 * (1 - np.exp(-t / 0.2) * np.cos(w * t)), 16.0, 4.0
    # (1 - 3 s) / (s + 1)^2 style: dips against the step before rising
    yield "dip", t, 4 + 12 * (1 - np.exp(-5 * t) * (1 + 20 * t)), 4.0, 16.0
    yield (
        "offset",
        t,
        16 + 8 * (1 - np.exp(-t / 0.05) * np.cos(3 * w * t)) * 1.01,
        16.0,
        24.0,
    )


@pytest.mark.parametrize("dt", [1e-3, 1 / 90])
def test_step_info_equals_python_control(dt):
    """Rise time and settling time within one sample (here: equal, same sample rule),
    overshoot and undershoot within 0.1 % of the step."""
    for name, t, y, a, b in responses(dt):
        ours = step_info(t, y, a, b, tail=0.5)
        ref = reference_info(t, y, a, b)
        assert ours.rise_time == pytest.approx(ref["RiseTime"], abs=1e-9), name
        assert ours.overshoot == pytest.approx(ref["Overshoot"], abs=0.1), name
        assert ours.undershoot == pytest.approx(ref["Undershoot"], abs=0.1), name
        if math.isnan(ref["SettlingTime"]):
            assert math.isnan(ours.settling_time), name
        else:
            assert ours.settling_time == pytest.approx(ref["SettlingTime"], abs=1e-9), name


def test_the_cases_behave_as_named():
    cases = {n: step_info(t, y, a, b, tail=0.5) for n, t, y, a, b in responses(1e-3)}
    assert cases["first order"].overshoot == 0 and cases["first order"].undershoot == 0
    assert cases["underdamped fall"].overshoot > 30  # goes far below the 4 target
    assert cases["dip"].undershoot > 10 and cases["dip"].overshoot == 0
    # 1 % above 24 at the end: the seed's steady-state error relative to the level
    assert cases["offset"].steady_state_error == pytest.approx(8 * 0.01 / 24 * 100, rel=1e-3)


@pytest.fixture(scope="module")
def staircase():
    """The seed's staircase on the quasi-static plant at the 1 kHz loop (short holds)."""
    import dataclasses

    cfg = dataclasses.replace(LoopConfig.upgrade(), plant="quasi-static")
    lp = ClosedLoop(cfg)
    lp.calibrate(duration=10.0, form="monotone")
    hold = 1.5
    return lp.run(lambda t: steps(t, LEVELS, hold), duration=hold * len(LEVELS)), hold


@pytest.mark.slow
def test_every_step_of_a_run_is_reported_and_equals_python_control(staircase):
    res, hold = staircase
    infos = step_table(res, LEVELS, hold)
    assert [(round(i.start, 3), i.end) for i in infos[1:]] == list(
        zip(LEVELS[:-1], LEVELS[1:], strict=True)
    )
    assert len(infos) == len(LEVELS)
    # the run starts at rest at the first level: that hold has no step metrics
    assert infos[0].start == infos[0].end and infos[0].reasons["rise_time"] == "no step"
    assert math.isfinite(infos[0].steady_state_error)
    for k, info in enumerate(infos[1:], start=1):
        m = (res.t >= k * hold) & (res.t < (k + 1) * hold)
        ref = reference_info(res.t[m], res.displacement[m], info.start, info.end)
        assert info.rise_time == pytest.approx(ref["RiseTime"], abs=1e-3)
        assert info.overshoot == pytest.approx(ref["Overshoot"], abs=0.1)
        assert info.undershoot == pytest.approx(ref["Undershoot"], abs=0.1)
        assert math.isfinite(info.steady_state_error)
    # the paper-keyed picks are the same numbers
    m, _ = step_metrics(res, LEVELS, hold)
    assert m["fall 16→4 mm (ms)"] == pytest.approx(infos[4].rise_time * 1e3)
    assert m["steady-state error 24 mm (%)"] == infos[2].steady_state_error


def test_paper_comparison_marks_where_ours_is_worse():
    ours = {k: v * 2 for k, v in PAPER.items()}
    ours["sine lag (deg)"] = 1.0
    ours["ramp error, rising (%)"] = math.nan
    rows = {r["metric"]: r for r in paper_comparison(ours)}
    assert rows["rise 4→16 mm (ms)"]["worse"] is True
    assert rows["sine lag (deg)"]["worse"] is False
    assert rows["ramp error, rising (%)"]["worse"] is None


def _result(t, y, r):
    z = np.zeros_like(t)
    return LoopResult(t, r, y, y, z, z, z)


def test_ramp_and_sine_metrics_of_known_responses():
    t = np.arange(0.0, 20.0, 1e-3)
    r = triangle(t)
    res = _result(t, r + 0.0002, r)  # a constant 0.2 mm error on both ramps
    rm = ramp_metrics(res)
    # % of the ramp segment's own range (one sample short of 20 mm)
    assert rm["ramp_rising_error_pct"] == pytest.approx(0.0002 / 0.02 * 100, rel=1e-3)
    assert rm["ramp_falling_error_pct"] == pytest.approx(0.0002 / 0.02 * 100, rel=1e-3)
    assert rm["ramp_max_error_m"] == pytest.approx(0.0002, rel=1e-9)
    t = np.arange(0.0, 9.0, 1e-3)
    ph = 2 * np.pi * 0.2 * t
    r = 0.014 - 0.01 * np.cos(ph)
    y = 0.014 - 0.009 * np.cos(ph - math.radians(10))
    sm = sine_metrics(_result(t, y, r))
    assert sm["sine_lag_deg"] == pytest.approx(10.0, abs=1e-6)
    assert sm["sine_amplitude_ratio"] == pytest.approx(0.9, rel=1e-9)


@pytest.mark.slow
def test_control_command_reports_every_step_and_plots_only_when_asked(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    args = ["control", "--upgrade", "--calibration-duration", "8"]
    assert main([*args, "--json", "-"]) == 0
    out = capsys.readouterr()
    res = json.loads(out.out)  # stdout is the JSON alone
    assert [s["to_m"] for s in res["steps"]] == [0.004, 0.016, 0.024, 0.016, 0.004]
    for s in res["steps"]:
        assert {"rise_time_s", "overshoot_pct", "undershoot_pct", "settling_time_s"} <= set(s)
    assert "every step" in out.err and "fall 16→4 mm" in out.err
    assert list(tmp_path.iterdir()) == []  # no figure without --plot
    assert main([*args, "--duration", "1", "--quiet", "--plot", "run.png"]) == 0
    assert (tmp_path / "run.png").stat().st_size > 10_000
