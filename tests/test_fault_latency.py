"""How fast the health monitor names a fault (detected by the pipeline within one output
window, with a status flag) and the two faults only the DC balance sees: a partial
leak under kV and, with one tone, an Rs rise against a loss. Every stream comes from the
circuit simulator (`selfsense.sim.faults`)."""

import math
from dataclasses import replace

import numpy as np
import pytest
from selfsense import SelfsenseError
from selfsense.health import Fault, HealthConfig
from selfsense.pipeline import records
from selfsense.sim import faults

SHIFTS = (0.1, 0.3, 0.5, 0.7, 0.9)  # onsets as fractions of a window


def _latency(s, words, bit) -> float:
    """Windows from the onset to the end of the first window raising ``bit`` (inf: never)."""
    hits = np.flatnonzero(words & bit)
    return (
        ((int(hits[0]) + 1) * s.window_length - s.onset) / s.window_length
        if hits.size
        else math.inf
    )


IMPEDANCE = [
    ("breakdown", "seed", {}),
    ("breakdown", "upgrade", dict(rp=1e5, hv=20.0)),
    ("open circuit", "seed", {}),
    ("open circuit", "upgrade", {}),
    ("short", "seed", {}),
    ("short", "upgrade", {}),
]


@pytest.mark.parametrize("name,board_name,kw", IMPEDANCE, ids=[f"{b}-{n}" for n, b, _ in IMPEDANCE])
def test_impedance_faults_are_named_within_the_bounds(name, board_name, kw):
    # any bit in the window the fault starts in; its own bit by the first window whose
    # tail (the last tone period) is past the fault's transient: <= 1 window for onsets in
    # the first half of a window, <= 2 windows for any onset
    fn = faults.SCENARIOS[name]
    for seed, shift in enumerate(SHIFTS):
        cfg, n = faults.board(board_name)
        s = fn(board_name, onset=0.2 + shift * n / cfg.fs, seed=seed, **kw)
        w = s.run(s.pipeline(health=HealthConfig()))["faults"]
        own, first = _latency(s, w, s.fault), _latency(s, w, Fault(0xFFFF) & ~Fault.SAFE_STATE)
        assert first <= 1.0, (shift, first)
        assert own <= (1.0 if shift <= 0.5 else 2.0), (shift, own)


@pytest.mark.parametrize("board_name", ["seed", "upgrade"])
def test_a_frozen_channel_is_named_within_a_quarter_tone_period(board_name):
    cfg, n = faults.board(board_name)
    run = int(
        math.ceil(HealthConfig().stuck_periods * cfg.fs / cfg.resolved_tones[0].frequency)
    )  # 10 / 25 samples
    s = faults.clean(board_name, 0.2, seed=3)
    k = 10 * n  # window 10
    for at, window in [(k + n - 2 * run, 10), (k + n - run // 2, 11)]:
        codes = s.codes.copy()
        codes[at:, 1] = codes[at, 1]
        w = replace(s, codes=codes).run(s.pipeline(health=HealthConfig()))["faults"]
        assert not np.any(w[:10] & Fault.STUCK)
        assert int(np.flatnonzero(w & Fault.STUCK)[0]) == window, (at - k, Fault.names(w[window]))


def test_one_tone_rs_rise_is_electrode_under_hv_and_breakdown_at_zero_volt():
    # under HV the DC balance shows the loss does not conduct: ELECTRODE; at 0 V nothing can
    # tell it from a loss, and the monitor stays on the safe side
    s = faults.electrode_single_tone("seed", hv=1000.0)
    w = s.run(s.pipeline(health=HealthConfig()))["faults"]
    k0 = s.onset // s.window_length
    assert np.all(w[k0:] & Fault.ELECTRODE) and not np.any(w & (Fault.BREAKDOWN | Fault.LEAK))
    s0 = faults.electrode_single_tone("seed", hv=0.0)
    w0 = s0.run(s0.pipeline(health=HealthConfig()))["faults"]
    assert np.all(w0[k0:] & Fault.BREAKDOWN) and not np.any(w0 & Fault.ELECTRODE)
    # off: the loss is a breakdown whatever the DC says
    w1 = s.run(s.pipeline(health=HealthConfig(dc_loss_fraction=0.0)))["faults"]
    assert np.all(w1[k0:] & Fault.BREAKDOWN) and not np.any(w1 & Fault.ELECTRODE)


def test_a_breakdown_under_hv_stays_a_breakdown():
    # it conducts at DC (the leak through Rp): not renamed ELECTRODE, on either board
    for b, kw in [("seed", dict(hv=200.0)), ("upgrade", dict(rp=1e5, hv=20.0))]:
        s = faults.breakdown(b, **kw)
        w = s.run(s.pipeline(health=HealthConfig()))["faults"]
        assert np.any(w & Fault.BREAKDOWN) and not np.any(w & Fault.ELECTRODE), b


def _leak_run(s, health):
    pipe = s.pipeline(health=health)
    n, out, g = s.window_length, [], []
    for k in range(len(s.codes) // n):
        pipe.drive = float(s.hv[k * n : (k + 1) * n].mean())
        out.append(int(records(pipe.process(s.codes[k * n : (k + 1) * n]))["faults"][-1]))
        g.append(pipe.dc_leak[0])
    return np.array(out), np.array(g)


def test_partial_leak_is_seen_at_dc_with_its_conductance():
    # 30 MΩ at 1 kV: tan δ = 0.027 at 1 kHz and 200 pF, far below max_tan_delta
    rp = 30e6
    s = faults.partial_leak("seed", rp=rp, hv=1000.0, seed=2)
    w, g = _leak_run(s, HealthConfig(clear_windows=1))
    k0 = s.onset // s.window_length
    assert not np.any(w[:k0]) and not np.any(w & Fault.BREAKDOWN)
    first = int(np.flatnonzero(w & Fault.LEAK)[0])
    assert k0 <= first <= k0 + 2
    # the estimate is 1/Rp less the simulated supply's decay: it reaches the transducer at
    # DC only through Rpp = 6.4 GΩ, so Cf + Ca discharge through Rp (τ = 3.2 nF · 30 MΩ ≈ 0.1 s)
    tau = (3000e-12 + float(faults.hasel_ca(1000.0))) * rp
    t = (np.arange(len(g)) + 0.5) * s.window_length / s.config.fs - s.onset / s.config.fs
    k = np.arange(first, first + 5)
    np.testing.assert_allclose(g[k] * rp, np.exp(-t[k] / tau), rtol=0.15)
    assert np.all(np.isnan(g[:k0]) | (np.abs(g[:k0]) < HealthConfig().leak_conductance))


def test_leaks_below_the_conductance_threshold_are_not_flagged():
    for rp, want in [(1e9, False), (3e7, True)]:
        s = faults.partial_leak("seed", rp=rp, hv=3000.0, seed=4)
        w, _ = _leak_run(s, HealthConfig())
        assert bool(np.any(w & Fault.LEAK)) == want, rp


@pytest.mark.parametrize(
    "key,value",
    [
        ("stuck_periods", 0.5),
        ("tail_periods", 2.0),
        ("tail_residual", 0.1),
        ("leak_conductance", 1e-8),
        ("leak_charge", 0.2),
        ("leak_current", 2e-6),
        ("leak_windows", 8),
        ("dc_loss_fraction", 0.25),
    ],
)
def test_the_new_thresholds_are_part_of_the_checkpoint_fingerprint(key, value):
    s = faults.clean("seed", 0.1)
    a = s.pipeline(health=HealthConfig())
    a.process(s.codes[:1000])
    b = s.pipeline(health={**HealthConfig().to_dict(), key: value})
    with pytest.raises(SelfsenseError, match="configuration"):
        b.restore(a.checkpoint())
    s.pipeline(health=HealthConfig()).restore(a.checkpoint())  # the same thresholds: accepted
