"""Simulated steady-state phasors against the exact AC solution.

``sim.ac_solution`` is the core's forward model (``selfsense.forward``, from impedances:
Zsup = Rpp ∥ (Rps + 1/jωCf)), not the simulator's state-space form, and is itself checked
against the pure-Python twin ``selfsense.reference.solve.forward``; so these tests check
the network equations, the integrator and the chain discretisation together. With the tones exact (the default) the network's
tone phasor is exact to rounding and the codes carry the chain's ≈ 2.35e-3·(ωh)³; with
the tones integrated (``exact_tones=False``, and with DDS), measured errors (TR-BDF2,
error ≈ 0.032·(ωh)²):

=============  ========  ===========  =========================
fs / f         substeps  Vm error     tolerance asserted here
=============  ========  ===========  =========================
1 MHz/10 kHz   1         1.3e-4       3e-4
1 MHz/10 kHz   2         3.1e-5       6e-5
1 MHz/10 kHz   4         7.8e-6       2e-5
40 kHz/1 kHz   4         6.4e-5       1.2e-4
40 kHz/1 kHz   10        1.0e-5       2e-5
=============  ========  ===========  =========================
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from selfsense import demodulate, sim


@pytest.mark.parametrize(
    "net",
    [
        sim.Board.seed(),
        sim.Board.seed().replace(circuit={"rs": 50.0, "rm": 390e3}, supply={"rpp": math.inf}),
        sim.Board.seed().replace(circuit={"ct": 1e-9}, supply={"cf": 1e-9}),
    ],
)
@pytest.mark.parametrize("f, ca, rp", [(1e3, 200e-12, math.inf), (1e4, 470e-12, 2e9)])
def test_ac_solution_is_the_forward_model(net, f, ca, rp):
    from selfsense.reference.solve import forward, supply_impedance

    got = sim.ac_solution(net, f, ca, rp=rp, vnet=12.0 * np.exp(0.3j))
    c, sp = net.circuit, net.supply
    (want,) = forward([ca], c.rm, c.ct, c.rs, rp, sp.rps, sp.rpp, sp.cf, f, 12.0 * np.exp(0.3j))
    for k in ("vm", "vj", "vo", "ia", "im"):
        assert got[k] == pytest.approx(getattr(want, k), rel=1e-12, abs=1e-300), k
    zsup = supply_impedance(sp.rps, sp.rpp, sp.cf, f)
    assert got["zsup"] == pytest.approx(zsup, rel=1e-12)


def hi_res(cfg: sim.SimulationConfig) -> sim.SimulationConfig:
    cfg.board = cfg.board.replace(vm={"adc": {"bits": 24}}, vnet={"adc": {"bits": 24}})
    return cfg


@pytest.mark.parametrize(
    "fs,f,m,tol",
    [
        (1e6, 10e3, 1, 3e-4),
        (1e6, 10e3, 2, 6e-5),
        (1e6, 10e3, 4, 2e-5),
        (40e3, 1e3, 4, 1.2e-4),
        (40e3, 1e3, 10, 2e-5),
    ],
)
def test_vm_phasor_matches_ac_solution(fs, f, m, tol):
    # integrated tones (the formulation used with DDS)
    cfg = sim.SimulationConfig(
        board=sim.Board.seed().replace(fs=fs, f=f), substeps=m, exact_tones=False
    )
    per = int(fs / f)
    run = sim.simulate(cfg, 20 * per / fs, ca=200e-12, record=True)
    x = demodulate(run.internals["vm"], f, fs, 20 * per)[0, 0]
    want = sim.ac_solution(cfg.board, f, 200e-12, vnet=12.0)["vm"]
    err = abs(x / want - 1)
    assert err < tol, err
    # and the error really is second order: it is not far below the prediction either
    pred = sim.TRBDF2_ERROR_CONSTANT * (2 * math.pi * f / (fs * m)) ** 2
    assert 0.3 * pred < err < 3 * pred, (err, pred)


@pytest.mark.parametrize(
    "fs,f,m", [(1e6, 10e3, 1), (40e3, 1e3, 1), (200e3, 10e3, 1), (200e3, 10e3, 2)]
)
def test_exact_tones(fs, f, m):
    # the tone's response is carried in closed form: the network state is exact to
    # rounding whatever the step; in ADC codes the chain's third-order error remains
    cfg = hi_res(sim.SimulationConfig(board=sim.Board.seed().replace(fs=fs, f=f), substeps=m))
    per = int(round(fs / f))
    run = sim.simulate(cfg, 20 * per / fs, ca=470e-12, rp=2e9, record=True)
    x = demodulate(run.internals["vm"], f, fs, 20 * per)[0, 0]
    want = sim.ac_solution(cfg.board, f, 470e-12, rp=2e9, vnet=12.0)["vm"]
    assert abs(x / want - 1) < 1e-11
    _, vm = sim.phasors_from_codes(run.codes, cfg, f, 10 * per, window="rect")
    err = np.max(np.abs(vm[1:] / want - 1))
    pred = sim.CHAIN_ERROR_CONSTANT * (2 * math.pi * f / (fs * m)) ** 3
    assert 0.3 * pred < err < 3 * pred, (err, pred)


def test_auto_substeps_meets_its_target():
    for fs, f in [(1e6, 10e3), (40e3, 1e3), (200e3, 10e3)]:
        for exact in (True, False):
            cfg = hi_res(
                sim.SimulationConfig(board=sim.Board.seed().replace(fs=fs, f=f), exact_tones=exact)
            )
            per = int(round(fs / f))
            run = sim.simulate(cfg, 20 * per / fs, ca=470e-12, rp=2e9, record=True)
            want = sim.ac_solution(cfg.board, f, 470e-12, rp=2e9, vnet=12.0)["vm"]
            _, vm = sim.phasors_from_codes(run.codes, cfg, f, 10 * per, window="rect")
            err = np.max(np.abs(vm[1:] / want - 1))
            assert err < 4e-5, (fs, f, exact, cfg.resolved_substeps, err)
    # with exact tones the paper's and the upgrade's configurations need one substep
    assert (
        sim.SimulationConfig(board=sim.Board.seed().replace(fs=1e6, f=10e3)).resolved_substeps == 1
    )
    assert (
        sim.SimulationConfig(board=sim.Board.seed().replace(fs=40e3, f=1e3)).resolved_substeps == 1
    )


def test_adc_codes_match_chain_response():
    # through the chain (INA, 10:1, 10 kHz Butterworth, +1.25 V, 24-bit ADC) and back
    cfg = hi_res(sim.seed_board(substeps=10))
    run = sim.simulate(cfg, 0.02, ca=200e-12)
    vnet, vm = sim.phasors_from_codes(run.codes, cfg, 1e3, 400, window="rect")
    want = sim.ac_solution(cfg.board, 1e3, 200e-12, vnet=12.0)["vm"]
    assert np.max(np.abs(vm / want - 1)) < 3e-5
    assert np.max(np.abs(vnet / 12.0 - 1)) < 1e-5
    # the mean code is the level shift
    assert abs(run.codes[:, 1].mean() * cfg.board.vm.adc.lsb - 1.25) < 1e-5


def test_multitone_superposes():
    cfg = hi_res(
        sim.SimulationConfig(
            board=sim.Board.upgrade(),
            tones=[sim.Tone(6.0, 10e3), sim.Tone(4.0, 30e3, 0.5)],
            substeps=8,
        )
    )
    run = sim.simulate(cfg, 1e-3, ca=300e-12, record=True)
    for tone in cfg.tones:
        x = demodulate(run.internals["vm"], tone.frequency, 1e6, 1000)[0, 0]
        want = sim.ac_solution(
            cfg.board, tone.frequency, 300e-12, vnet=tone.amplitude * np.exp(1j * tone.phase)
        )["vm"]
        assert abs(x / want - 1) < 5e-5


def test_dds_quantises_frequency_and_amplitude():
    cfg = sim.seed_board(dds=True)
    run = sim.simulate(cfg, 0.05, ca=200e-12, record=True)
    vg = run.internals["vg"]
    # 10-bit DAC: values on a grid of 12/511 V
    step = 12.0 / 511
    assert np.max(np.abs(vg / step - np.round(vg / step))) < 1e-9
    # tuning word: f = round(1 kHz · 2^28 / 25 MHz) · 25 MHz / 2^28
    fq = round(1e3 * 2**28 / 25e6) * 25e6 / 2**28
    assert fq != 1e3
    ph = np.angle(demodulate(vg, fq, 40e3, 2000)[:, 0])
    assert np.ptp(ph) < 2e-3  # no drift at the quantised frequency


def test_hv_coupled_current_is_the_charge_derivative():
    # Design notes §1 case: Ca = 200 pF ± 50 % and HV 3 kV ± 1 kV, both at 5 Hz, generator
    # off, started settled at 3 kV (Ca holds the DC; Cf none). At 5 Hz the junction is at
    # ≈ 0 V and Rpp is open (τ = Rpp·(Ca + Cf) ≈ 20 s), so Ca and Cf in series share the HV
    # changes and the island between them keeps its charge: q − Cf·u_Cf = Ca(0)·3 kV with
    # u_Ca + u_Cf = vhv, i.e. q = Ca·(Ca(0)·3 kV + Cf·vhv)/(Ca + Cf) (quasi-static: the
    # network's time constants are µs). That charge's current flows through Rm:
    # Vm = −Rm·dq/dt (amplitude ≈ 0.47 V). A capacitance-form model (dropping v·dC/dt)
    # would miss a third of it.
    cfg = sim.seed_board(substeps=8)
    cfg.tones = []
    cfg.board = cfg.board.replace(clamp={"v": math.inf})
    w = 2 * np.pi * 5

    def ca(t):
        return 200e-12 * (1 + 0.5 * np.sin(w * t))

    hv = sim.waveforms.sine(1000, 5, offset=3000)
    run = sim.simulate(cfg, 0.4, ca=ca, command=hv, record=True)
    t = run.t
    cf = cfg.board.supply.cf
    tt = np.linspace(0, 0.4, 400_001)
    q = ca(tt) * (ca(0.0) * 3000.0 + cf * hv(tt)) / (ca(tt) + cf)
    want = -cfg.board.circuit.rm * np.interp(t, tt, np.gradient(q, tt))
    sel = t > 0.05
    err = np.max(np.abs(run.internals["vm"][sel] - want[sel])) / np.max(np.abs(want))
    assert np.max(np.abs(want)) > 0.4
    assert err < 2e-3, err
    # and the rectangular 40-cycle window leaks it into the 1 kHz bin far more than Hann
    lf = run.internals["vm"][4000:]
    rect = np.max(np.abs(demodulate(lf, 1e3, 40e3, 1600, window="rect")[:, 0]))
    hann = np.max(np.abs(demodulate(lf, 1e3, 40e3, 1600, window="hann")[:, 0]))
    assert 1e-3 < rect < 1e-2 and hann < 1e-5, (rect, hann)
