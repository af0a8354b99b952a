"""The paper-noise preset reproduces the seed's reported capacitance noise through the
paper's own processing (40 kHz, 1 kHz, 400-sample rectangular DFT, phasor solve):
≈ 1 pF p-p without HV, ≈ 100 pF p-p with HV at 0 g, ≈ 50 pF at 100 g. p-p over 10 s
(≈ 1000 estimates, fixed seeds); tolerance ±25 % (the p-p of 1000 Gaussian draws itself
varies by ≈ ±10 % between seeds)."""

from __future__ import annotations

import numpy as np
import pytest
from selfsense import PeanoHasel, sim


def peak_to_peak(load_g: float, hv: float, seed: int) -> float:
    ca = float(PeanoHasel().capacitance(hv, load_g * 1e-3 * 9.81))
    cfg = sim.seed_board(noise=sim.paper_noise(seed=seed, load_g=load_g))
    r = sim.round_trip(cfg, 10.0, ca=ca, command=hv, window_length=400, window="rect")
    return float(np.ptp(r.ca_est[5:]))


@pytest.mark.parametrize(
    "load_g,hv,want", [(0.0, 0.0, 1e-12), (0.0, 5500.0, 100e-12), (100.0, 5500.0, 50e-12)]
)
def test_reported_noise_levels(load_g, hv, want):
    got = peak_to_peak(load_g, hv, seed=7)
    print(f"load {load_g} g, HV {hv} V: {got * 1e12:.2f} pF p-p (paper ≈ {want * 1e12:.0f})")
    assert 0.75 < got / want < 1.25
