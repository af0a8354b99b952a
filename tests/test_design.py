"""Noise bound, sensitivities and the design helper (selfsense.design)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from selfsense import Chain, Circuit, PhaseDetector, Supply, forward, solve_capacitance
from selfsense.design import (
    ca_gradient,
    design,
    noise_bound,
    phasor_sigma,
    sensitivity,
    window_variance_factor,
)

BOARD = Circuit.authors_board()
SUPPLY = Supply.authors_firmware()


@pytest.mark.parametrize(
    "window, want", [("rect", 1.0), ("hann", 1.5), ("blackman", 1.7268), ("flattop", 3.7702)]
)
def test_window_variance_factor(window, want):
    assert window_variance_factor(window, 400) == pytest.approx(want, rel=2e-4)


@pytest.mark.parametrize(
    "window",
    ["rect", "hann", "hamming", "blackman", "blackmanharris", "flattop", ("kaiser", 8.6)],
)
@pytest.mark.parametrize("n", [2, 7, 400, 1001])
def test_window_variance_factor_matches_the_reference_weights(window, n):
    # the core detector's window (read off its impulse response) against the pure-Python twin
    from selfsense.reference.demod import window_weights

    w = np.asarray(window_weights(window, n))
    assert window_variance_factor(window, n) == pytest.approx(
        n * np.sum(w * w) / np.sum(w) ** 2, rel=1e-12
    )
    if window != "flattop":  # (explicit weights must be >= 0; the flat top dips below 0)
        w = np.clip(w, 0.0, None)  # -1e-17 round-off at the ends
        assert window_variance_factor(list(w), n) == pytest.approx(
            n * np.sum(w * w) / np.sum(w) ** 2, rel=1e-12
        )


@pytest.mark.parametrize("window", ["rect", "hann"])
def test_phasor_sigma_matches_the_detector_on_pure_noise(window):
    """E|X|^2 of the detector on white noise is 4 s^2 sum(w^2)/sum(w)^2 (to 4 %)."""
    rng = np.random.default_rng(5)
    n, m, s = 400, 3000, 0.7
    det = PhaseDetector(1e3, 40e3, n, channels=1, window=window)
    x = det.process(s * rng.standard_normal(n * m))[:, 0]
    assert math.sqrt(np.mean(np.abs(x) ** 2)) == pytest.approx(phasor_sigma(s, n, window), rel=0.04)
    # circular: real and imaginary parts share it evenly
    assert x.real.var() / x.imag.var() == pytest.approx(1.0, abs=0.1)


def test_sensitivity_matches_the_closed_form_of_a_plain_rc_divider():
    """Ct -> 0, supply -> short, Rs = 0: Vm = A e^{j theta} with Vnet = V real gives
    Ca = A / (w Rm V sin theta): dCa/dA = Ca/A and dCa/dtheta = -Ca cot(theta)."""
    c = Circuit(rm=100e3, ct=1e-18, rs=0.0)
    s = Supply(rps=0.0, rpp=math.inf, cf=1.0)
    f, v, ca = 1e3, 5.0, 1e-9
    sens = sensitivity(ca, c, s, f, v)
    vm = sens.vm[0]
    a, th = abs(vm), np.angle(vm)
    assert sens.d_amplitude[0] == pytest.approx(ca / a, rel=1e-6)
    assert sens.d_phase[0] == pytest.approx(-ca / math.tan(th), rel=1e-6)
    assert sens.relative_amplitude[0] == pytest.approx(1.0, rel=1e-6)


def test_gradient_predicts_small_perturbations():
    """A first-order check of ca_gradient against direct solves (1e-6 relative steps)."""
    vm = complex(forward(470e-12, BOARD, SUPPLY, 1e3, 12.0).vm)
    g = ca_gradient(12.0, vm, BOARD, SUPPLY, 1e3)[0]
    rng = np.random.default_rng(0)
    for _ in range(5):
        d = 1e-5 * (rng.standard_normal(4))
        dn, dm = complex(d[0], d[1]), complex(d[2], d[3])
        got = solve_capacitance(12.0 + dn, vm + dm, BOARD, SUPPLY, 1e3) - solve_capacitance(
            12.0, vm, BOARD, SUPPLY, 1e3
        )
        assert got == pytest.approx(float(g @ d), rel=1e-3)


def _monte_carlo(window, quantize, noise_rms, ca=470e-12, m=3000, seed=2):
    """Two noisy ADC channels -> PhaseDetector -> de-embedding -> phasor solve."""
    chain = Chain.seed_board()
    f, fs, n = 1e3, 40e3, 400
    vnet = 12.0
    vm = complex(forward(ca, BOARD, SUPPLY, f, vnet).vm)
    t = np.arange(n * m)
    rng = np.random.default_rng(seed)
    chans = []
    for v in (vnet, vm):
        p = chain.codes_phasor(v, f) * chain.adc.lsb  # pin-volts phasor
        pin = (
            chain.offset
            + np.real(p * np.exp(2j * math.pi * f * t / fs))
            + noise_rms * rng.standard_normal(t.size)
        )
        chans.append(
            chain.quantize(pin).astype(np.int16)
            if quantize
            else (pin - chain.adc.v_min) / chain.adc.lsb
        )
    det = PhaseDetector(f, fs, n, channels=2, window=window)
    x = det.process(chans)
    est = solve_capacitance(chain.deembed(x[:, 0], f), chain.deembed(x[:, 1], f), BOARD, SUPPLY, f)
    bound = noise_bound(
        ca,
        BOARD,
        SUPPLY,
        f,
        vnet,
        window_length=n,
        noise_rms=noise_rms,
        window=window,
        chain_vm=chain,
        quantization=quantize,
    )
    return est, bound


@pytest.mark.parametrize("window", ["rect", "hann"])
def test_monte_carlo_spread_sits_on_the_bound_for_white_noise(window):
    """3000 windows of synthetic noisy samples (2 mV rms white at the ADC pin, float):
    the estimator's Ca spread is within [0.9, 1.2] x the predicted std (for rect that is
    the Cramer-Rao bound itself; for Hann the bound times sqrt(1.5)), and unbiased."""
    est, b = _monte_carlo(window, quantize=False, noise_rms=2e-3)
    ratio = est.std() / b.std_ca[0]
    assert 0.9 < ratio < 1.2, ratio
    assert abs(est.mean() - 470e-12) < 4 * est.std() / math.sqrt(est.size)
    if window == "rect":
        assert b.std_ca[0] == b.crb_ca[0]
    else:
        assert b.std_ca[0] / b.crb_ca[0] == pytest.approx(math.sqrt(1.5))


def test_monte_carlo_with_12_bit_quantisation():
    """Real 12-bit int16 codes with 1 LSB of white noise: the bound with LSB/sqrt(12) added
    in quadrature still predicts the spread to within [0.9, 1.2]."""
    lsb = Chain.seed_board().adc.lsb
    est, b = _monte_carlo("rect", quantize=True, noise_rms=lsb)
    ratio = est.std() / b.std_ca[0]
    assert 0.9 < ratio < 1.2, ratio
    assert b.sample_sigma[1] == pytest.approx(lsb * math.sqrt(1 + 1 / 12))


def test_bound_scales_as_the_theory_says():
    kw = dict(
        window_length=400, noise_rms=1e-3, quantization=False, chain_vm=Chain.seed_board(), fs=40e3
    )
    b1 = noise_bound(470e-12, BOARD, SUPPLY, 1e3, 12.0, **kw)
    b2 = noise_bound(470e-12, BOARD, SUPPLY, 1e3, 6.0, **kw)
    assert b2.std_ca[0] / b1.std_ca[0] == pytest.approx(2.0, rel=1e-6)  # half the amplitude
    kw4 = dict(kw, window_length=1600)
    b4 = noise_bound(470e-12, BOARD, SUPPLY, 1e3, 12.0, **kw4)
    assert b1.std_ca[0] / b4.std_ca[0] == pytest.approx(2.0, rel=1e-6)  # 4x the samples
    known = noise_bound(470e-12, BOARD, SUPPLY, 1e3, 12.0, vnet_measured=False, **kw)
    assert known.std_ca[0] < b1.std_ca[0]
    assert b1.update_rate == 100.0
    with pytest.raises(ValueError, match="window_length"):
        noise_bound(470e-12, BOARD, SUPPLY, 1e3, 12.0, window_length=1)


def test_design_recommends_rm_and_checks_ct_and_the_adc():
    chain = Chain.seed_board()
    d = design((96e-12, 1259e-12), SUPPLY, f=1e3, vnet=12.0, window_length=400, chain=chain)
    i = int(np.argmin(d.worst_relative_std))
    assert d.rm == d.candidates[i]
    assert np.all(d.worst_relative_std[i] <= d.worst_relative_std)
    # The recommendation beats the authors' 31.1 kohm on the worst case of their range.
    authors = noise_bound(
        np.geomspace(96e-12, 1259e-12, 9),
        Circuit(rm=31.1e3, ct=220e-12),
        SUPPLY,
        1e3,
        12.0,
        window_length=400,
        noise_rms=1e-3,
        chain_vm=chain,
    ).relative_std.max()
    assert d.worst_relative_std[i] < authors
    assert 0 < d.transducer_current_fraction <= 1
    assert d.pin_range[0] < chain.offset < d.pin_range[1]
    # A large Ct is flagged; so is an amplifier gain that clips the ADC.
    big_ct = design(
        (96e-12, 1259e-12), SUPPLY, f=1e3, vnet=12.0, window_length=400, ct=10e-9, chain=chain
    )
    assert any("Ct" in w for w in big_ct.warnings)
    clip = design(
        (96e-12, 1259e-12), SUPPLY, f=1e3, vnet=12.0, window_length=400, chain=chain.with_gain(3.0)
    )
    assert clip.clip_margin < 0 and any("clipping" in w for w in clip.warnings)
    weak = design(
        (96e-12, 1259e-12),
        SUPPLY,
        f=1e3,
        vnet=0.5,
        window_length=400,
        chain=chain,
        rm_candidates=[31.1e3],
    )
    assert (
        weak.range_used < 0.1
        and weak.suggested_gain > 1
        and any("span" in w for w in weak.warnings)
    )
    s = design(
        (96e-12, 1259e-12), SUPPLY, f=1e3, vnet=12.0, window_length=400, criterion="sensitivity"
    )
    assert s.rm == s.candidates[int(np.argmax(s.worst_sensitivity))]
    with pytest.raises(ValueError, match="ca_range"):
        design((0.0, 1e-9), SUPPLY, f=1e3, vnet=1.0, window_length=400)


def test_a_board_gives_the_defaults_and_explicit_arguments_override():
    from selfsense import Board
    from selfsense.errors import ParameterError

    b = Board.preset("firmware_v5")
    grid = np.geomspace(96e-12, 1259e-12, 5)
    by_board = noise_bound(grid, board=b, noise_rms=1e-3)
    explicit = noise_bound(
        grid,
        b.circuit,
        b.supply,
        b.f,
        b.amplitude,
        window_length=400,  # ten cycles of the board's tone
        noise_rms=1e-3,
        chain_vm=b.vm,
        chain_vnet=b.vnet,
        fs=b.fs,
    )
    np.testing.assert_array_equal(by_board.std_ca, explicit.std_ca)
    assert by_board.update_rate == 100.0
    louder = noise_bound(grid, board=b, vnet=24.0, noise_rms=1e-3)
    assert np.all(louder.std_ca < by_board.std_ca)  # vnet overrides the board's amplitude
    d = design((96e-12, 1259e-12), board=b)
    same = design(
        (96e-12, 1259e-12),
        b.supply,
        f=b.f,
        vnet=b.amplitude,
        window_length=400,
        ct=b.circuit.ct,
        rs=b.circuit.rs,
        chain=b.vm,
        chain_vnet=b.vnet,
        fs=b.fs,
    )
    assert d.rm == same.rm and d.update_rate == same.update_rate == 100.0
    np.testing.assert_array_equal(d.relative_std, same.relative_std)
    fast = design((96e-12, 1259e-12), board=b, f=2e3)
    assert fast.update_rate == 200.0  # ten cycles of the 2 kHz tone: 200 samples
    with pytest.raises(ParameterError, match="supply is needed"):
        design((96e-12, 1259e-12), f=1e3, vnet=12.0, window_length=400)
    with pytest.raises(ParameterError, match="circuit is needed"):
        noise_bound(470e-12, window_length=400)
