"""Closed-loop metrics against closed forms, and the harness closing the loop through the
self-sensing path (never the plant's truth)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from selfsense.control import ClosedLoop, LoopConfig, sine_lag, step_info, steps, tracking_error


def test_step_info_of_a_first_order_response():
    tau = 0.1
    t = np.linspace(0, 2.0, 20001)
    y = 4.0 + 12.0 * (1 - np.exp(-t / tau))
    info = step_info(t, y, 4.0, 16.0)
    assert info.rise_time == pytest.approx(tau * math.log(9), rel=1e-3)  # 10-90 % of e^-t/tau
    assert info.overshoot == pytest.approx(0.0, abs=1e-9)
    assert info.settling_time == pytest.approx(tau * math.log(50), rel=1e-3)  # 2 % band
    # mean of the 12 e^(-t/tau) residual over the last second, % of 16
    assert info.steady_state_error == pytest.approx(
        100 * 12 * tau * (np.exp(-10) - np.exp(-20)) / 16, rel=1e-3
    )


def test_step_info_downward_overshoot_and_reasons():
    t = np.linspace(0, 3, 3001)
    w = 2 * np.pi * 2
    y = 16 - 12 * (1 - np.exp(-t / 0.2) * np.cos(w * t))  # underdamped fall 16 -> 4
    info = step_info(t, y, 16.0, 4.0)
    assert info.overshoot > 30  # goes well below 4
    assert math.isfinite(info.rise_time)
    stuck = step_info(t, 4 + 0.5 * (t > 1), 4.0, 16.0)
    assert math.isnan(stuck.rise_time) and "never reached" in stuck.reasons["rise_time"]
    assert math.isnan(stuck.settling_time) and "outside" in stuck.reasons["settling_time"]
    ringing = step_info(t, 16 + np.sin(40 * t), 4.0, 16.0)
    assert math.isnan(ringing.settling_time)


def test_tracking_error_and_sine_lag():
    t = np.linspace(0, 5, 5001)
    r = 0.014 - 0.01 * np.cos(2 * np.pi * 0.2 * t)
    lag = 7.92
    y = 0.014 - 0.01 * np.cos(2 * np.pi * 0.2 * t - math.radians(lag))
    assert sine_lag(t, y, r, 0.2) == pytest.approx(lag, abs=1e-6)
    assert tracking_error(r + 0.0002, r) == pytest.approx(0.0002 / 0.02 * 100, rel=1e-9)
    assert math.isnan(tracking_error(np.ones(3), np.ones(3)))


@pytest.fixture(scope="module")
def loop():
    lp = ClosedLoop(LoopConfig())
    lp.calibrate(duration=20.0, form="monotone")
    return lp


def test_loop_tracks_steps_through_self_sensing(loop):
    r = loop.run(lambda t: steps(t, (0.004, 0.016, 0.024), 4.0), duration=12.0)
    for i, level in enumerate((0.004, 0.016, 0.024)):
        hold_end = (r.t > 4.0 * (i + 1) - 1.0) & (r.t < 4.0 * (i + 1))  # last second of each hold
        assert np.mean(r.displacement[hold_end]) == pytest.approx(level, abs=0.0006), i
        assert np.mean(r.estimate[hold_end]) == pytest.approx(level, abs=0.0003), (
            i
        )  # the PID drives the estimate
    assert np.all(r.hv >= 0) and np.all(r.hv <= 6000)
    assert r.wall_time < 10.0


def test_feedback_uses_the_estimate_not_the_truth(loop):
    """With a calibration that reads 2 mm high, the loop holds the *estimate* on target and
    the true displacement settles 2 mm low: the plant's truth is never fed back."""
    c = ClosedLoop(LoopConfig(), calibration=_Shifted(loop.calibration, 0.002))
    r = c.run(lambda t: np.full_like(t, 0.016), duration=4.0)
    tail = r.t > 3.0
    assert np.mean(r.estimate[tail]) == pytest.approx(0.016, abs=3e-4)
    assert np.mean(r.displacement[tail]) == pytest.approx(0.014, abs=6e-4)


class _Shifted:
    """A calibration read ``dx`` high: the same curve, sampled over its fitted range."""

    def __init__(self, cal, dx):
        from selfsense._core import CalibrationMap

        lo, hi = cal.metadata["input_range"]
        x = np.linspace(lo, hi, 32)
        self.core = CalibrationMap.monotone(x, np.asarray(cal(x)) + dx)


def test_upgrade_config_is_the_seeds_future_work():
    c = LoopConfig.upgrade()
    assert (c.fs, c.f, c.hop, c.fs / c.hop) == (1e6, 10e3, 1000, 1000.0)


def test_quasi_static_plant_tracks_too():
    lp = ClosedLoop(LoopConfig(plant="quasi-static"))
    lp.calibrate(duration=20.0, form="monotone")
    r = lp.run(lambda t: np.full_like(t, 0.016), duration=3.0)
    assert np.mean(r.displacement[r.t > 2.0]) == pytest.approx(0.016, abs=6e-4)
    with pytest.raises(ValueError, match="plant must be"):
        ClosedLoop(LoopConfig(plant="magic")).run(lambda t: t, duration=0.1)


@pytest.mark.slow
def test_relay_tuning_makes_the_1khz_loop_faster():
    """The upgrade (1 MHz ADC, 10 kHz sine, 1 kHz loop): relay-tuned gains step faster
    than the seed's gains on the same plant."""
    import dataclasses

    from selfsense.control.experiment import step_metrics

    cfg = dataclasses.replace(LoopConfig.upgrade(), plant="quasi-static")
    lp = ClosedLoop(cfg)
    lp.calibrate(duration=20.0, form="monotone")
    ref = lambda t: steps(t, (0.004, 0.016), 1.5)  # noqa: E731
    seed = step_metrics(lp.run(ref, duration=3.0), levels=(0.004, 0.016), hold=1.5)[0][
        "rise 4→16 mm (ms)"
    ]
    g = lp.relay_tune(duration=4.0)
    assert g["ku"] > 0 and 0.005 < g["tu"] < 0.5
    lp.config.gains = {k: g[k] for k in ("kp", "ki", "kd")}
    tuned = step_metrics(lp.run(ref, duration=3.0), levels=(0.004, 0.016), hold=1.5)[0][
        "rise 4→16 mm (ms)"
    ]
    assert tuned < 0.5 * seed, (tuned, seed)
