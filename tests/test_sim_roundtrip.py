"""Round trip: simulated ADC codes → PhaseDetector → chain de-embedding → Ca (issue 4,
item 5, harness).

The project's solver (``selfsense.solve_capacitance``) is being written on another branch;
until it lands these tests close the loop with the exact complex phasor inversion of the
design notes §2 (five lines, below), which is independent of the simulator's state-space
form. ``sim.round_trip`` takes any ``solve(vm, vnet, f, network)``: switching to the
project's solver is one argument.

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

import numpy as np
import pytest

from selfsense import sim


def exact_solve(vm, vnet, f, network, rs=None):
    """Ca from de-embedded phasors, exact complex solve (design notes §2), lossless Ca."""
    w = 2 * np.pi * f
    rs = network.rs if rs is None else rs
    zsup = sim.ac_solution(network, f, 1e-10)["zsup"]
    im = vm / network.rm
    vj = vnet - vm
    ia = im - 1j * w * network.ct * vj
    va = vj - ia * zsup
    zt = va / ia
    return -1.0 / (w * np.imag(zt - rs))


CA = lambda t: 200e-12 * (1 + 0.5 * np.sin(2 * np.pi * 1.0 * t))


def run(cfg, window, hv: bool, n_win, duration):
    cmd = sim.waveforms.sine(1000, 5, offset=3000) if hv else 0.0
    return sim.round_trip(cfg, duration, ca=CA, window_length=n_win, window=window, command=cmd, solve=exact_solve)


def hi_res(cfg):
    cfg.signal.bits = 24
    cfg.reference.bits = 24
    cfg.network.zener_v = float("inf")
    return cfg


@pytest.mark.parametrize("hv", [False, True])
def test_seed_rate_round_trip_hann_within_0p1_percent(hv):
    r = run(hi_res(sim.seed_board()), "hann", hv, 400, 1.0)
    err = np.max(np.abs(r.relative_error))
    print(f"seed, hann, hv={hv}: max |dCa/Ca| = {err:.2e}")
    assert err < 1e-3


@pytest.mark.parametrize("hv", [False, True])
def test_upgrade_round_trip_hann_within_0p1_percent(hv):
    r = run(hi_res(sim.upgrade_board()), "hann", hv, 1000, 0.25)
    err = np.max(np.abs(r.relative_error))
    print(f"upgrade, hann, hv={hv}: max |dCa/Ca| = {err:.2e}")
    assert err < 1e-3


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
