"""One board through the whole path, for every preset: the simulator's ADC codes over a
capacitance sweep -> ``build_pipeline(board=...)`` -> Ca -> a calibration fitted on a
displacement law -> the closed loop on the simulated actuator with that board; and the
command line doing the same with the board stored in a recording.

Tolerances
----------
* Ca over the sweep (noise-free simulation, so the only error is the ADC's quantisation):
  the quantisation error of a tone sampled coherently (an integer number of samples per
  cycle) repeats every cycle, so it does not average over a window's cycles as white noise
  would. The white-noise model of :func:`selfsense.design.noise_bound` (LSB/sqrt(12) on
  each channel, no other noise) is therefore scaled by sqrt(cycles per window) (sqrt(10)):
  ``|Ca/Ca_true - 1| <= 6 sqrt(10) sigma_white(Ca)``. Measured worst case over the 12
  levels x 5 presets: 3.4 sqrt(10) sigma_white (firmware_v5 at 220 pF, 3.1e-3 relative).
  At 470 pF the 12-bit presets reach 1.4e-5 to 1.3e-4 and the 16-bit upgrade 3e-6: the
  test also asserts 1e-3 (12-bit) and 1e-4 (16-bit) there.
* The calibration reproduces the displacement law at the fitted points to 1 um (measured
  1e-13 m: a monotone interpolant through them).
* The loop (circuit plant, the board's simulator with the Trek model; a 4 -> 12 mm step at
  50 ms, 0.4 s): starts at 4 mm (within 0.1 mm), covers at least 75 % of the step by the
  end (measured 101-103 %), the self-sensed estimate the PID sees ends within 0.5 mm of the
  setpoint (measured 0.10-0.12 mm) and the true displacement within 0.6 mm (measured
  0.22-0.25 mm, still settling from a small overshoot), and the HV stays in [0, hv_max].
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from selfsense import Board, sim
from selfsense.calibration import fit
from selfsense.cli import main
from selfsense.control import ClosedLoop, LoopConfig, steps
from selfsense.design import noise_bound
from selfsense.pipeline import build_pipeline, records
from selfsense.transducers import HaselArm, weight

PRESETS = tuple(Board.presets())
LEVELS = np.array(
    [160e-12, 220e-12, 330e-12, 470e-12, 680e-12, 1e-9, 1.5e-9, 2.2e-9, 3.3e-9, 4e-9, 4.5e-9]
    + [4.9e-9]
)
HOLD = 6  # windows per level; the first two (the step's transient) are not scored
CYCLES = 10  # sensing cycles per window (build_pipeline's default)


def _law():
    """The synthetic displacement law x = g(Ca): the arm's quasi-static C(V) -> x(V) under
    the loop's 20 g, so the controlled variable is the arm's displacement."""
    arm = HaselArm()
    q = arm.quasi_static(np.linspace(0.0, 6000.0, 121), weight(0.02))
    c, x = np.asarray(q.capacitance), np.asarray(q.displacement)
    return lambda ca: np.interp(ca, c, x)


g = _law()


@pytest.fixture(scope="module", params=PRESETS)
def sensed(request):
    """(board, sensed Ca per window (levels x scored windows))."""
    b = Board.preset(request.param)
    n = round(CYCLES * b.fs / b.f)
    ca = np.repeat(LEVELS, HOLD * n)
    run = sim.simulate(sim.SimulationConfig(board=b), ca.size / b.fs, ca=ca)
    r = records(build_pipeline(board=b).process(np.ascontiguousarray(run.codes)))
    assert len(r["ca"]) == LEVELS.size * HOLD
    assert np.all(r["solve_status"] == 0)
    return b, r["ca"].reshape(LEVELS.size, HOLD)[:, 2:]


def test_sweep_recovers_ca_to_quantisation(sensed):
    b, est = sensed
    rel = np.abs(est / LEVELS[:, None] - 1).max(axis=1)
    n = round(CYCLES * b.fs / b.f)
    white = noise_bound(LEVELS, board=b, window_length=n, noise_rms=0.0).relative_std
    tol = 6 * math.sqrt(CYCLES) * white
    assert np.all(rel <= tol), (repr(b), rel / (math.sqrt(CYCLES) * white))
    at470 = rel[list(LEVELS).index(470e-12)]
    assert at470 < (1e-4 if b.vm.adc.bits >= 16 else 1e-3), at470


def test_calibration_then_closed_loop(sensed):
    b, est = sensed
    ca = est.ravel()
    x = g(np.repeat(LEVELS, est.shape[1]))
    cal = fit(ca, x, "monotone")
    assert np.max(np.abs(np.asarray(cal(ca)) - x)) < 1e-6
    loop = ClosedLoop(LoopConfig(board=b, plant="circuit"), calibration=cal)
    assert loop.board == b and loop.config.fs == b.fs and loop.config.f == b.f
    res = loop.run(lambda t: steps(t, (0.004, 0.012), 0.05), duration=0.4)
    assert res.displacement[0] == pytest.approx(0.004, abs=1e-4)
    end = slice(-5, None)  # the last 5 loop periods (55 ms)
    x_end = float(np.mean(res.displacement[end]))
    assert x_end - 0.004 > 0.75 * (0.012 - 0.004), x_end
    assert float(np.nanmean(res.estimate[end])) == pytest.approx(0.012, abs=5e-4)
    assert x_end == pytest.approx(0.012, abs=6e-4)
    assert np.all(res.hv >= 0) and np.all(res.hv <= loop.config.hv_max)


def test_the_loop_harness_builds_everything_from_its_board():
    b = Board.preset("firmware_v5")
    cfg = LoopConfig(board="firmware_v5")
    assert cfg.board == b and (cfg.fs, cfg.f, cfg.window_length, cfg.hop) == (40e3, 1e3, 480, 444)
    with pytest.raises(AttributeError):
        cfg.fs = 1e6  # type: ignore[misc]  # read from the board: one truth
    loop = ClosedLoop(cfg)
    circuit = loop._plant()
    assert circuit.sim_config.board == b and circuit.board == b
    quasi = ClosedLoop(LoopConfig(board=b, plant="quasi-static"))._plant()
    assert quasi.source.board == b
    assert (quasi.source.chain_vnet, quasi.source.chain_vm) == (b.vnet, b.vm)
    up = LoopConfig.upgrade()
    assert up.board == Board.upgrade() and (up.fs, up.f, up.hop) == (1e6, 10e3, 1000)
    # circuit/supply arguments change the board's parts, for the plant and the pipeline
    other = ClosedLoop(cfg, supply=Board.seed().supply)
    assert other.board == b.replace(supply=Board.seed().supply) and cfg.board == b
    # default window: whole cycles spanning the 90 Hz hop (23 cycles of 20 samples)
    assert LoopConfig(board=b.replace(f=2e3)).window_length == 460


def test_cli_simulate_then_estimate_uses_the_stored_board(tmp_path, capsys):
    rec = tmp_path / "x.npz"
    args = ["simulate", "--board", "firmware_v5", "--transducer", "capacitor"]
    args += ["--capacitance", "2.2e-9", "--hv", "dc", "--hv-offset", "2000", "--duration", "0.2"]
    assert main([*args, "-o", str(rec), "--quiet"]) == 0
    from selfsense.io import load

    r = load(rec)
    assert Board.from_dict(r.meta["board"]) == Board.preset("firmware_v5")
    ca_true = float(np.mean(r.columns["ca_true"]))
    capsys.readouterr()

    def estimate(*extra):
        assert main(["estimate", str(rec), "--json", "-", "--quiet", *extra]) == 0
        return json.loads(capsys.readouterr().out)

    got = estimate()
    # 20 windows with the board's ADC and amplifier noise: 4 standard errors of the mean
    sem = got["ca_std_pF"] / math.sqrt(got["windows"])
    assert got["solved"] == got["windows"] == 20
    assert got["ca_mean_pF"] == pytest.approx(ca_true * 1e12, abs=4 * sem)  # measured 1.5 sem
    # the stored board matters: the seed board's supply and Rs read 3.6 % high
    wrong = estimate("--board", "seed")
    assert wrong["ca_mean_pF"] / (ca_true * 1e12) - 1 > 0.02


def test_cli_control_runs_on_the_upgrade_board(tmp_path, capsys):
    args = ["control", "--board", "upgrade", "--plant", "quasi-static"]
    args += ["--calibration-duration", "2", "--duration", "0.3", "--plot", "", "--json", "-"]
    assert main([*args, "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["board"]["preset"] == "upgrade" and out["board"]["fs"] == 1e6
    assert out["plant"] == "quasi-static" and out["loop_rate_hz"] == pytest.approx(90.0, rel=1e-3)
    assert math.isfinite(out["rms_error_m"])
