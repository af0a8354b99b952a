"""Multi-tone identification of Rs, Ca, G = 1/Rp (selfsense.identify)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.optimize import least_squares
from selfsense import SelfsenseError
from selfsense.circuit import Circuit, Supply
from selfsense.identify import HELD_G, FitStatus, ParamStatus, identify, identify_impedance
from selfsense.reference.identify import fit_window, param_statuses
from selfsense.solve import forward, solve_capacitance

TAU = 2 * math.pi
BOARD = Circuit(rm=31.1e3, ct=220e-12)
SUPPLY = Supply(rps=70.7, rpp=6.4e9, cf=3000e-12)


def zt_model(f, rs, ca, g):
    return rs + 1 / (g + 1j * TAU * np.asarray(f) * ca)


def phasors(f, rs, ca, rp, vnet=12.0):
    """Exact (vnet, vm) per tone for one transducer state, by the forward model."""
    c = Circuit(rm=BOARD.rm, ct=BOARD.ct, rs=rs, rp=rp)
    vm = np.array([complex(forward(ca, c, SUPPLY, fk, vnet).vm) for fk in f])
    return np.full(len(f), vnet, dtype=complex), vm


# ---------------------------------------------------------------- exact recovery


@pytest.mark.parametrize(
    "rs, ca, rp",
    [
        (1.0, 200e-12, None),  # the seed's transducer: Rs tiny, lossless
        (5e3, 1e-9, 1e7),  # lossy dielectric
        (20e3, 470e-12, 1e6),  # degraded electrode, leaky dielectric
        (100.0, 96e-12, 1e9),
    ],
)
@pytest.mark.parametrize("f", [[500.0, 2000.0], [1e3, 3e3, 9e3]])
def test_identify_recovers_noise_free_parameters(rs, ca, rp, f):
    vnet, vm = phasors(f, rs, ca, rp)
    r = identify(vnet, vm, BOARD, SUPPLY, f)
    assert r.status[0] == FitStatus.OK
    assert r.ca[0] == pytest.approx(ca, rel=1e-8)
    # Rs is seen against |Zt|: absolute tolerance relative to the impedance scale.
    zscale = 1 / (TAU * f[0] * ca)
    assert abs(r.rs[0] - rs) < 1e-7 * zscale
    g = 0.0 if rp is None else 1 / rp
    assert abs(r.g[0] - g) < 1e-8 * TAU * f[0] * ca


def test_lossless_dielectric_is_g_zero_not_a_divergence():
    f = [500.0, 2000.0]
    zt = zt_model(f, 1e3, 470e-12, 0.0)
    r = identify_impedance(f, zt)
    assert r.status[0] == FitStatus.OK
    assert r.g[0] == pytest.approx(0.0, abs=1e-12 * TAU * 500 * 470e-12)
    assert np.isinf(r.rp[0]) or r.rp[0] > 1e12
    # Re Zt rising with frequency is what a negative conductance would do (Re Zd = G/|Y|^2
    # falls as 1/w^2 for G > 0): unbounded, G comes out < 0; bounded, it is held at 0.
    zt_noisy = zt + np.array([-3e3, 3e3])
    free = identify_impedance(f, zt_noisy, nonnegative=False)
    assert free.g[0] < 0
    held = identify_impedance(f, zt_noisy)
    assert held.status[0] == FitStatus.OK
    assert held.g[0] == 0.0 and held.held[0] & HELD_G
    assert np.isinf(held.rp[0])


# ---------------------------------------------------------------- core == reference


@given(
    rs=st.floats(0.0, 1e5),
    log_ca=st.floats(math.log(10e-12), math.log(100e-9)),
    log_tand=st.floats(math.log(1e-6), math.log(3.0)),
    f0=st.floats(100.0, 1e4),
    ratio=st.floats(1.5, 20.0),
    k=st.integers(2, 4),
    noise=st.floats(0.0, 0.02),
    seed=st.integers(0, 2**31 - 1),
)
def test_core_matches_reference(rs, log_ca, log_tand, f0, ratio, k, noise, seed):
    ca = math.exp(log_ca)
    f = f0 * ratio ** np.linspace(0, 1, k)
    g = math.exp(log_tand) * TAU * f0 * ca
    z = zt_model(f, rs, ca, g)
    rng = np.random.default_rng(seed)
    z = z * (1 + noise * (rng.standard_normal(k) + 1j * rng.standard_normal(k)))
    core = identify_impedance(f, z)
    ref = fit_window(list(TAU * f), list(z))
    assert core.status[0] == ref[7]
    if ref[7] != FitStatus.OK:
        assert core.rs_status[0] == core.g_status[0] == ParamStatus.NOT_FITTED
        return
    # the parameter statuses follow the reference's rule on the reference's estimates
    # (except where a standard deviation sits on a threshold to rounding)
    want = param_statuses(ref, list(TAU * f), list(z))
    scales = (np.abs(z).min(), TAU * f.min() * ref[1])
    for got, w, v, var, scale in zip(
        (core.rs_status[0], core.g_status[0]),
        want,
        (ref[0], ref[2]),
        (ref[3][0][0], ref[3][2][2]),
        scales,
        strict=True,
    ):
        sd = math.sqrt(var)
        edge = min(abs(sd - 0.01 * scale) / scale, abs(2 * sd - v) / (abs(v) + scale))
        assert got == w or edge < 1e-6, (got, w, v, sd, scale)
    sc = (abs(ref[0]) + np.abs(z).max(), ref[1], abs(ref[2]) + TAU * f.max() * ref[1])
    # Agreement to 1e-7 of the parameter's scale, or (where the problem is ill-conditioned
    # and both stop on the Mahalanobis criterion) to 1e-3 standard errors.
    sd = np.sqrt(np.abs(np.diag(np.array(ref[3]))))
    for got, want, s, e in zip((core.rs[0], core.ca[0], core.g[0]), ref[:3], sc, sd, strict=True):
        assert abs(got - want) <= 1e-7 * s + 1e-3 * e
    if noise > 1e-4:  # noise-free, the residual-scaled covariance is rounding noise
        cov_ref = np.array(ref[3])
        d = np.sqrt(np.diag(cov_ref))
        corr = cov_ref / np.outer(d, d)
        # Rounding in the two implementations is amplified by the conditioning.
        tol = max(1e-5, 1e-14 * np.linalg.cond(corr))
        assert np.allclose(np.diag(core.cov[0]), d**2, rtol=tol)
        assert np.allclose(core.cov[0] / np.outer(d, d), corr, atol=tol)
    # Held bits agree, except on the knife edge where the truth sits on the bound and the
    # two differ only by rounding (then both values are within tolerance of 0).
    for bit, got, s_ in ((1, core.rs[0], sc[0]), (2, core.g[0], sc[2])):
        if (core.held[0] & bit) != (ref[6] & bit):
            assert abs(got) <= 1e-7 * s_


# ---------------------------------------------------------------- against scipy


def test_weighted_fit_is_the_least_squares_optimum():
    """scipy's trust-region solver on the same weighted residuals finds the same point."""
    rng = np.random.default_rng(7)
    f = np.array([700.0, 2100.0, 6300.0])
    z0 = zt_model(f, 2e3, 330e-12, 1 / 5e6)
    sigma = 0.01 * np.abs(z0)
    z = z0 + sigma / math.sqrt(2) * (rng.standard_normal(3) + 1j * rng.standard_normal(3))
    r = identify_impedance(f, z, sigma, nonnegative=False)

    def res(x):
        d = (z - zt_model(f, x[0] * 1e3, x[1] * 1e-10, x[2] * 1e-7)) * math.sqrt(2) / sigma
        return np.concatenate([d.real, d.imag])

    sp = least_squares(res, [1.0, 3.0, 1.0], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    x = sp.x * [1e3, 1e-10, 1e-7]
    for got, want, sd in zip(
        (r.rs[0], r.ca[0], r.g[0]), x, (r.std_rs[0], r.std_ca[0], r.std_g[0]), strict=True
    ):
        assert abs(got - want) < 1e-5 * sd
    assert r.chi2[0] == pytest.approx(float(np.sum(res(sp.x) ** 2)), rel=1e-8)


# ---------------------------------------------------------------- uncertainties


def test_reported_covariance_matches_monte_carlo_spread():
    """With known per-tone noise the reported std matches the empirical spread (to 8 %)."""
    rng = np.random.default_rng(1)
    f = np.array([500.0, 1500.0, 4500.0])
    z0 = zt_model(f, 3e3, 470e-12, 1 / 2e7)
    sigma = 2e-3 * np.abs(z0)
    n = 4000
    z = z0 + sigma / math.sqrt(2) * (rng.standard_normal((n, 3)) + 1j * rng.standard_normal((n, 3)))
    r = identify_impedance(f, z, sigma, nonnegative=False)
    assert np.all(r.status == FitStatus.OK)
    for est, sd in ((r.rs, r.std_rs), (r.ca, r.std_ca), (r.g, r.std_g)):
        ratio = est.std() / np.median(sd)
        assert 0.92 < ratio < 1.08, ratio
    # chi2 with dof = 2K - 3 = 3 degrees of freedom: mean 3.
    assert r.chi2.mean() == pytest.approx(3.0, rel=0.08)
    # Without sigma the residual-scaled std is right on average too.
    r2 = identify_impedance(f, z, nonnegative=False)
    assert np.mean(r2.std_ca**2) / r.ca.var() == pytest.approx(1.0, rel=0.1)


def test_phasor_noise_propagates_to_the_fit():
    """Given phasor noise, identify's std_ca matches the spread of noisy-phasor fits (10 %)."""
    rng = np.random.default_rng(3)
    f = np.array([1e3, 3e3])
    vnet, vm = phasors(f, 500.0, 300e-12, 5e7)
    sn, sm = 1e-4, 1e-4
    n = 3000
    noise = lambda: (rng.standard_normal((n, 2)) + 1j * rng.standard_normal((n, 2))) / math.sqrt(2)  # noqa: E731
    r = identify(
        vnet + sn * noise(),
        vm + sm * noise(),
        BOARD,
        SUPPLY,
        f,
        sigma_vnet=sn,
        sigma_vm=sm,
        nonnegative=False,
    )
    assert np.all(r.status == FitStatus.OK)
    assert r.ca.std() / np.median(r.std_ca) == pytest.approx(1.0, abs=0.1)
    assert abs(r.ca.mean() - 300e-12) < 4 * r.ca.std() / math.sqrt(n) + 1e-3 * r.ca.std()


# ---------------------------------------------------------------- degradation and breakdown


def test_time_series_detects_electrode_degradation_and_dielectric_breakdown():
    """Rs ramps 10 ohm -> 8 kohm over 20 s; at t = 14 s the dielectric breaks down (Rp: inf
    -> 2 Mohm over 2 s). The fit tracks Rs and Ca within 4 sigma throughout and flags the
    breakdown (G > 5 sigma_G) only after it happened."""
    rng = np.random.default_rng(11)
    f = np.array([1e3, 2.5e3, 6e3])
    t = np.linspace(0, 20, 201)
    rs = 10 + (8e3 - 10) * t / 20
    g = np.where(t < 14, 0.0, np.clip((t - 14) / 2, 0, 1) / 2e6)
    ca = 200e-12 * (1 + 0.2 * np.sin(TAU * 0.25 * t))
    vnet = np.full((t.size, 3), 12.0 + 0j)
    vm = np.empty((t.size, 3), complex)
    for i in range(t.size):
        c = Circuit(rm=BOARD.rm, ct=BOARD.ct, rs=rs[i], rp=None if g[i] == 0 else 1 / g[i])
        for k, fk in enumerate(f):
            vm[i, k] = complex(forward(ca[i], c, SUPPLY, fk, 12.0).vm)
    s = 2e-4  # phasor noise, V

    def noisy():
        return (
            s * (rng.standard_normal(vm.shape) + 1j * rng.standard_normal(vm.shape)) / math.sqrt(2)
        )

    r = identify(vnet + noisy(), vm + noisy(), BOARD, SUPPLY, f, sigma_vnet=s, sigma_vm=s)
    assert np.all(r.status == FitStatus.OK)
    assert np.all(np.abs(r.rs - rs) < 4 * r.std_rs + 1e-9)
    assert np.all(np.abs(r.ca - ca) < 4 * r.std_ca)
    z_g = r.g / r.std_g
    assert np.all(z_g[t < 14] < 4), z_g[t < 14].max()
    assert np.all(z_g[t >= 15] > 5), z_g[t >= 15].min()
    # Electrode degradation: the Rs trend is visible (slope within 5 % of the truth).
    slope = np.polyfit(t, r.rs, 1)[0]
    assert slope == pytest.approx((8e3 - 10) / 20, rel=0.05)
    # A single-tone lossless solve misreads the breakdown as a capacitance change
    # (Ca (1 + tan^2 delta), +16 % at 1 kHz); the multi-tone Ca stays on the truth.
    single = solve_capacitance(vnet[:, 0], vm[:, 0], BOARD, SUPPLY, f[0])
    assert np.all(single[t >= 16] / ca[t >= 16] - 1 > 0.1)
    assert np.all(np.abs(single[t < 14] / ca[t < 14] - 1) < 1e-6)
    assert np.all(np.abs(r.ca[t >= 16] / ca[t >= 16] - 1) < 0.02)


# ---------------------------------------------------------------- ill-posed input


def test_bad_configuration_raises_naming_f():
    z = zt_model([1e3, 2e3], 1e3, 1e-9, 0.0)
    with pytest.raises(SelfsenseError, match="f"):
        identify_impedance([1e3], z[:1])
    with pytest.raises(SelfsenseError, match="distinct"):
        identify_impedance([1e3, 1e3], z)
    with pytest.raises(SelfsenseError, match="f"):
        identify_impedance([1e3, -2e3], z)
    with pytest.raises(ValueError, match="sigma"):
        identify_impedance([1e3, 2e3], z, sigma=[1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="both"):
        identify(12.0 * np.ones(2), np.ones(2), BOARD, SUPPLY, [1e3, 2e3], sigma_vm=1e-3)


def test_bad_windows_get_a_status_not_an_exception():
    f = [1e3, 2e3]
    good = zt_model(f, 1e3, 1e-9, 1e-8)
    z = np.array([good, [np.nan, good[1]], good, [1 + 5j, 1 + 10j], good])
    sig = np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 0.0], [1.0, 1.0], [1.0, 1.0]])
    r = identify_impedance(f, z, sig)
    assert list(r.status) == [
        FitStatus.OK,
        FitStatus.NOT_FINITE,
        FitStatus.BAD_SIGMA,
        FitStatus.NOT_CAPACITIVE,
        FitStatus.OK,
    ]
    assert np.isnan(r.ca[[1, 2, 3]]).all() and np.isfinite(r.ca[[0, 4]]).all()
    # A failed tone solve (|vm| >= |vnet|) becomes NaN Zt, then NOT_FINITE for that window.
    r2 = identify(np.array([12.0, 12.0]), np.array([13.0, 1.0]), BOARD, SUPPLY, f)
    assert r2.status[0] == FitStatus.NOT_FINITE


def test_resistive_limit_is_singular_or_says_it_cannot_separate():
    """G >> w Ca: Zt ~ Rs + Rp; Rs and Rp cannot be told apart: no fit, or a huge std."""
    f = [1e3, 2e3]
    z = zt_model(f, 1e3, 1e-15, 1e-3)
    r = identify_impedance(f, z, nonnegative=False)
    assert r.status[0] in (FitStatus.SINGULAR, FitStatus.NO_CONVERGENCE) or r.std_rs[0] > 1e3 * 1e3
    assert r.status[0] != FitStatus.OK or np.isfinite(r.std_rs[0])


# ---------------------------------------------------------------- end to end


def test_three_simultaneous_tones_through_chain_detectors_and_fit():
    """Three tones (1, 2.5, 6 kHz; 4 V each) summed on the generator, both channels through
    the seed chain with 1 mV rms white noise at the ADC pin, one PhaseDetector per tone
    (integer cycles in 400 samples: the tones are orthogonal), de-embedded per tone,
    then identified. Truth recovered within 4 sigma on average over 400 windows, and the
    std the fit reports (from phasor_sigma) matches the spread to 15 %."""
    from selfsense import Chain, PhaseDetector
    from selfsense.design import phasor_sigma

    chain = Chain.seed_board()
    fs, n, m = 40e3, 400, 400
    f = np.array([1e3, 2.5e3, 6e3])
    rs, ca, rp = 2e3, 470e-12, 20e6
    vnet_k, vm_k = phasors(f, rs, ca, rp, vnet=4.0)
    t = np.arange(n * m)
    rng = np.random.default_rng(8)
    noise = 1e-3
    chans = []
    for v in (vnet_k, vm_k):
        pin = chain.offset + sum(
            np.real(
                chain.codes_phasor(v[k], f[k])
                * chain.adc.lsb
                * np.exp(2j * math.pi * f[k] * t / fs)
            )
            for k in range(3)
        )
        pin = pin + noise * rng.standard_normal(t.size)
        chans.append((pin - chain.adc.v_min) / chain.adc.lsb)
    vnet = np.empty((m, 3), complex)
    vm = np.empty((m, 3), complex)
    for k, fk in enumerate(f):
        x = PhaseDetector(fk, fs, n, channels=2).process(chans)
        vnet[:, k] = chain.deembed(x[:, 0], fk)
        vm[:, k] = chain.deembed(x[:, 1], fk)
    sig = np.array([phasor_sigma(noise, n) / abs(chain.response(fk)) for fk in f])
    r = identify(vnet, vm, BOARD, SUPPLY, f, sigma_vnet=sig, sigma_vm=sig, nonnegative=False)
    assert np.all(r.status == FitStatus.OK)
    for est, sd, truth in ((r.rs, r.std_rs, rs), (r.ca, r.std_ca, ca), (r.g, r.std_g, 1 / rp)):
        assert abs(est.mean() - truth) < 4 * est.std() / math.sqrt(m)
        assert est.std() / np.median(sd) == pytest.approx(1.0, abs=0.15)


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)


@given(
    zr=st.lists(finite_or_not, min_size=3, max_size=3),
    zi=st.lists(finite_or_not, min_size=3, max_size=3),
    s=st.lists(finite_or_not, min_size=3, max_size=3),
    use_sigma=st.booleans(),
    nonneg=st.booleans(),
)
def test_arbitrary_input_gives_a_status_never_an_exception(zr, zi, s, use_sigma, nonneg):
    z = np.array(zr, dtype=complex)
    z.imag = zi
    r = identify_impedance(
        [1e3, 2e3, 4e3], z, np.array(s) if use_sigma else None, nonnegative=nonneg
    )
    assert r.status[0] in set(FitStatus)
    if r.status[0] == FitStatus.OK:
        assert r.ca[0] > 0 and np.isfinite([r.rs[0], r.ca[0], r.g[0]]).all()
    else:
        assert np.isnan([r.rs[0], r.ca[0], r.g[0]]).all()


def test_low_level_binding_rejects_bad_arrays_with_value_errors():
    from selfsense import _core

    f = np.array([1e3, 2e3])
    z = np.ones((4, 3), complex)
    with pytest.raises(ValueError, match="K = 2"):
        _core.identify_impedance(f, z)
    with pytest.raises(ValueError, match="contiguous"):
        _core.identify_impedance(f, np.ones((4, 4), complex)[:, ::2])
    with pytest.raises(SelfsenseError, match="sigma"):
        _core.identify_impedance(f, np.ones((4, 2), complex), np.ones((1, 3)))
    with pytest.raises(TypeError):
        _core.identify_impedance(f, np.ones((4, 2), np.float32))


# ---------------------------------------------------------------- what the data determine


def noisy_windows(f, rs, ca, g, rel_noise, n, seed=0):
    rng = np.random.default_rng(seed)
    z0 = zt_model(f, rs, ca, g)
    sigma = rel_noise * np.abs(z0)
    noise = rng.standard_normal((n, len(f))) + 1j * rng.standard_normal((n, len(f)))
    return z0 + sigma / math.sqrt(2) * noise, sigma


def test_a_small_rs_under_noise_is_undetermined_never_ok_and_negative():
    """True Rs = 1 ohm beside a 1 nF transducer's tens of kilo-ohms, 3 % phasor noise: the
    windows' Rs scatter over hundreds of ohms (either sign without the bound) against a
    1 % resolution of 250 ohms. A negative Rs is never OK; a positive one is OK only three
    standard deviations above zero (by chance in about 0.13 % of windows, one-sided);
    Ca keeps its OK and its noise bound."""
    f = np.array([1e3, 2.5e3, 6e3])
    z, sigma = noisy_windows(f, 1.0, 1e-9, 0.0, 0.03, 4000, seed=3)
    for nonneg in (True, False):
        r = identify_impedance(f, z, sigma, nonnegative=nonneg)
        assert np.all(r.status == FitStatus.OK)
        assert np.median(r.std_rs) > 500.0  # ohms, around a 1 ohm truth
        ok = r.rs_ok
        assert ok.mean() < 0.005
        assert np.all(r.rs[ok] >= 3 * r.std_rs[ok])
        if not nonneg:
            neg = r.rs < 0
            assert 0.4 < neg.mean() < 0.6  # about half the windows come out negative
            assert np.all(r.rs_status[neg] == ParamStatus.NEGATIVE)
            assert np.all(r.rs_status[~neg & ~ok] == ParamStatus.UNDETERMINED)
        else:
            assert np.all(r.rs >= 0)
            assert np.all(r.rs_status[~ok] == ParamStatus.UNDETERMINED)
        # Ca is determined: its reported std matches its scatter
        assert np.std(r.ca) / np.median(r.std_ca) == pytest.approx(1.0, abs=0.12)
    # at 1 % noise the same Rs is resolved: its std is within 1 % of |Zt| (zero to 260 ohm)
    z, sigma = noisy_windows(f, 1.0, 1e-9, 0.0, 0.01, 500, seed=3)
    r = identify_impedance(f, z, sigma)
    assert np.all(r.rs_ok) and np.all(r.std_rs <= 0.01 * np.abs(z).min(axis=1))


def test_a_large_rs_is_determined_with_a_standard_deviation_that_matches_its_scatter():
    f = np.array([1e3, 2.5e3, 6e3])
    z, sigma = noisy_windows(f, 20e3, 1e-9, 1 / 5e7, 1e-3, 2000, seed=4)
    r = identify_impedance(f, z, sigma, nonnegative=False)
    assert np.all(r.status == FitStatus.OK)
    assert np.mean(r.rs_ok) > 0.999
    assert np.std(r.rs) / np.median(r.std_rs) == pytest.approx(1.0, abs=0.08)
    # G = 2e-8 S against w Ca = 6.3e-6 S: tan delta 3e-3, below the 0.01 resolution
    # and resolved by it (std within 1 % of w Ca)
    assert np.mean(r.rp_ok) > 0.999


def test_without_given_noise_the_residual_decides_and_noise_free_data_determine_all():
    f = np.array([1e3, 2.5e3, 6e3])
    exact = identify_impedance(f, zt_model(f, 1.0, 1e-9, 0.0))
    assert exact.rs_status[0] == ParamStatus.OK and exact.g_status[0] == ParamStatus.OK
    z, _ = noisy_windows(f, 1.0, 1e-9, 0.0, 0.05, 500, seed=5)
    r = identify_impedance(f, z)
    assert np.mean(r.rs_status == ParamStatus.OK) < 0.05


def test_resolution_is_validated_and_moves_the_threshold():
    f = np.array([1e3, 2.5e3, 6e3])
    z, sigma = noisy_windows(f, 1.0, 1e-9, 0.0, 1e-3, 300, seed=6)
    strict = identify_impedance(f, z, sigma, resolution=1e-4)
    loose = identify_impedance(f, z, sigma, resolution=0.5)
    assert np.mean(strict.rs_ok) < 0.05 and np.all(loose.rs_ok)
    with pytest.raises(SelfsenseError, match="resolution"):
        identify_impedance(f, z, sigma, resolution=0.0)
