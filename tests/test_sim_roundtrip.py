"""Round trip: simulated ADC codes → PhaseDetector → chain de-embedding → Ca (the
harness).

Each case runs through the project's solver (``selfsense.solve_capacitance``, method
"phasor", via ``sim.project_solve``, the default of ``sim.round_trip``) and, as an
independent check, through the exact complex phasor inversion of the design notes §2
(five lines, below).

With the HV drive on (3 kV ± 1 kV at 5 Hz, Ca 200 pF ± 50 % at 1 Hz), the HV-coupled
low-frequency current leaks into the sensing bin through a rectangular window; a Hann
window removes it. Noise off, 24-bit ADC (measured, max |Ca error| over the run):

====================  ======  ==========  ===========
set-up                window  no HV       HV on
====================  ======  ==========  ===========
40 kHz, 1 kHz, N=400  rect    (see test)  (see test)
40 kHz, 1 kHz, N=400  hann    < 1e-3      < 1e-3
1 MHz, 10 kHz, N=1000 hann    < 1e-3      < 1e-3
====================  ======  ==========  ===========
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from selfsense import sim


def exact_solve(vnet, vm, f, network, rs=None):
    """Ca from de-embedded phasors, exact complex solve (design notes §2), lossless Ca."""
    w = 2 * np.pi * f
    c = network.circuit
    rs = c.rs if rs is None else rs
    zsup = sim.ac_solution(network, f, 1e-10)["zsup"]
    im = vm / c.rm
    vj = vnet - vm
    ia = im - 1j * w * c.ct * vj
    va = vj - ia * zsup
    zt = va / ia
    return -1.0 / (w * np.imag(zt - rs))


def CA(t):
    return 200e-12 * (1 + 0.5 * np.sin(2 * np.pi * 1.0 * t))


def run(cfg, window, hv: bool, n_win, duration, solve=exact_solve):
    cmd = sim.waveforms.sine(1000, 5, offset=3000) if hv else 0.0
    return sim.round_trip(
        cfg, duration, ca=CA, window_length=n_win, window=window, command=cmd, solve=solve
    )


def hi_res(cfg):
    cfg.board = cfg.board.replace(vm={"adc": {"bits": 24}}, vnet={"adc": {"bits": 24}})
    cfg.board = cfg.board.replace(clamp={"v": math.inf})
    return cfg


@pytest.mark.parametrize(
    "solve", [sim.project_solve, exact_solve], ids=["solve_capacitance", "exact"]
)
@pytest.mark.parametrize("hv", [False, True])
def test_seed_rate_round_trip_hann_within_0p1_percent(hv, solve):
    r = run(hi_res(sim.seed_board()), "hann", hv, 400, 1.0, solve)
    err = np.max(np.abs(r.relative_error))
    print(f"seed, hann, hv={hv}, {solve.__name__}: max |dCa/Ca| = {err:.2e}")
    assert err < 1e-3


@pytest.mark.parametrize(
    "solve", [sim.project_solve, exact_solve], ids=["solve_capacitance", "exact"]
)
@pytest.mark.parametrize("hv", [False, True])
def test_upgrade_round_trip_hann_within_0p1_percent(hv, solve):
    r = run(hi_res(sim.upgrade_board()), "hann", hv, 1000, 0.25, solve)
    err = np.max(np.abs(r.relative_error))
    print(f"upgrade, hann, hv={hv}, {solve.__name__}: max |dCa/Ca| = {err:.2e}")
    assert err < 1e-3


@pytest.mark.parametrize("window", ["rect", "hann"])
def test_noise_spread_matches_the_cramer_rao_bound(window):
    # white ADC noise only (0.5 mV rms per channel at the ADC pins), 24-bit converter so
    # quantisation does not count; Ca constant, no HV.
    from selfsense import noise_bound

    cfg = hi_res(sim.seed_board(noise=sim.NoiseConfig(seed=11, adc_rms=0.5e-3)))
    r = sim.round_trip(cfg, 10.0, ca=300e-12, window_length=400, window=window)
    nb = noise_bound(
        300e-12,
        cfg.board.circuit,
        cfg.board.supply,
        1e3,
        12.0,
        window_length=400,
        noise_rms=0.5e-3,
        window=window,
        chain_vm=cfg.board.vm,
        chain_vnet=cfg.board.vnet,
        quantization=False,
    )
    sd = float(np.std(r.ca_est))
    bound = float(np.asarray(nb.std_ca).ravel()[0])
    print(
        f"{window}: std {sd:.3e} F, bound {bound:.3e} F, ratio {sd / bound:.3f} over {r.ca_est.size} windows"
    )
    assert abs(np.mean(r.ca_est) / 300e-12 - 1) < 3 * bound / 300e-12
    assert 0.85 < sd / bound < 1.15  # 1000 windows: the std estimate itself is good to ≈ 2 %


def test_rectangular_window_leaks_the_hv_current():
    cfg = hi_res(sim.seed_board())
    quiet = np.max(np.abs(run(cfg, "rect", False, 400, 1.0).relative_error))
    loud = np.max(np.abs(run(cfg, "rect", True, 400, 1.0).relative_error))
    hann = np.max(np.abs(run(cfg, "hann", True, 400, 1.0).relative_error))
    print(f"rect: no HV {quiet:.2e}, HV {loud:.2e}; hann HV {hann:.2e}")
    assert loud > 3 * hann
    assert loud > 2e-3  # the design notes' ≈ 0.4 % leak, seen through the solve


def test_seed_adc_resolution_alone():
    # the seed's 12-bit ADC with no noise: the quantisation error alone
    r = run(sim.seed_board(), "hann", False, 400, 0.5)
    err = np.max(np.abs(r.relative_error))
    print(f"seed 12-bit: max |dCa/Ca| = {err:.2e}")
    assert err < 1e-2
