"""Physics checks of the transducer models (selfsense.transducers).

Each test states the tolerance it uses and why. Independent checks recompute a quantity
by a different route (adaptive quadrature, root-finding on the volume constraint, finite
differences of the co-energy, direct minimisation of the potential) instead of calling the
code under test twice.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate, optimize
from selfsense.transducers import (
    EPSILON_0,
    CircularDea,
    CircularDeaParams,
    FoldedHasel,
    FoldedHaselParams,
    HaselArm,
    HaselArmParams,
    PeanoHasel,
    PeanoHaselParams,
    StretchSensor,
    StretchSensorParams,
    Transducer,
    weight,
)
from selfsense.transducers.hasel import lens_area_factor, open_gap_integral

W200 = weight(0.2)
W150 = weight(0.15)
W20 = weight(0.02)


# ----------------------------------------------------------------------------- helpers
def rise_fall_10_90(t: np.ndarray, y: np.ndarray) -> float:
    """10-90 % transition time of a monotone-ish step from y[0] to y[-1] (s)."""
    y0, y1 = y[0], y[-1]
    lo, hi = y0 + 0.1 * (y1 - y0), y0 + 0.9 * (y1 - y0)
    if y1 > y0:
        return float(t[np.argmax(y >= hi)] - t[np.argmax(y >= lo)])
    return float(t[np.argmax(y <= hi)] - t[np.argmax(y <= lo)])


def phase_of(t: np.ndarray, y: np.ndarray, f: float) -> float:
    """Phase (rad) of the fundamental at f over whole cycles."""
    return float(np.angle(np.sum((y - y.mean()) * np.exp(-2j * np.pi * f * t))))


def step_response(
    model: Transducer,
    v_on: float,
    load: float,
    fs: float = 10_000.0,
    t_on: float = 1.0,
    t_off: float = 2.0,
):
    t = np.arange(0.0, t_on + t_off, 1.0 / fs)
    v = np.where(t < t_on, v_on, 0.0)
    r = model.simulate(t, v, load, state=model.initial_state(0.0, load))
    on = t < t_on
    return (
        rise_fall_10_90(t[on], r.displacement[on]),
        rise_fall_10_90(t[~on], r.displacement[~on]),
        r,
    )


# ----------------------------------------------------------------------------- parameters
PARAM_CLASSES = [CircularDeaParams, StretchSensorParams, PeanoHaselParams, FoldedHaselParams]


@pytest.mark.parametrize("cls", PARAM_CLASSES)
def test_parameters_reject_non_positive_and_non_finite(cls):
    optional = {"viscous_time", "hydraulic_lag", "retention_gain", "parasitic_capacitance"}
    for f in dataclasses.fields(cls):
        default = f.default
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            continue
        bad_values = (
            [-1.0, math.nan, math.inf] if f.name in optional else [0.0, -1.0, math.nan, math.inf]
        )
        if isinstance(default, int):
            bad_values = [0, -3]
        for bad in bad_values:
            with pytest.raises(ValueError, match=f.name):
                cls(**{f.name: bad}) if cls is not StretchSensorParams else StretchSensor(
                    cls(**{f.name: bad})
                )


def test_arm_parameters_are_validated():
    for name in ("load_arm", "actuator_arm", "max_step"):
        with pytest.raises(ValueError, match=name):
            HaselArmParams(**{name: -0.1})
    with pytest.raises(ValueError, match="n_actuators"):
        HaselArmParams(n_actuators=0)


def test_overfilled_pouch_is_rejected():
    with pytest.raises(ValueError, match="liquid_volume"):
        PeanoHaselParams(liquid_volume=5e-6)  # > L² w / pi = 4.16 mL
    with pytest.raises(ValueError, match="electrode_length"):
        PeanoHaselParams(electrode_length=20e-3)


def test_bad_inputs_raise():
    act = PeanoHasel()
    with pytest.raises(ValueError, match="load"):
        act.quasi_static(1000.0, -1.0)
    with pytest.raises(ValueError, match="v"):
        act.quasi_static(math.nan, 1.0)
    with pytest.raises(ValueError, match="dt"):
        act.step(act.initial_state(), 1000.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="displacement"):
        act.voltage_for_displacement(1.0, W200)


# ----------------------------------------------------------------------------- interface
@pytest.mark.parametrize(
    "model,load",
    [
        (CircularDea(), 0.0),
        (StretchSensor(), 5e-3),
        (PeanoHasel(), W200),
        (FoldedHasel(), W150),
        (HaselArm(), W20),
    ],
)
def test_common_interface(model, load):
    assert isinstance(model, Transducer)
    v = np.linspace(0.0, 4000.0, 7)
    qs = model.quasi_static(v, load)
    for a in qs:
        assert a.shape == v.shape and np.all(np.isfinite(a))
    assert np.allclose(model.capacitance(v, load), qs.capacitance)
    st = model.initial_state(0.0, load)
    st, c, x = model.step(st, 1000.0, load, 1e-3)
    assert isinstance(c, float) and isinstance(x, float)
    st, c, x = model.step(st, np.full(100, 1000.0), load, 1e-5)
    assert c.shape == (100,) and x.shape == (100,)


# ----------------------------------------------------------------------------- DEA
def test_dea_initial_capacitance_and_lambda4_law():
    dea = CircularDea()
    # C0 = eps0 eps_r pi r0² / t0, t0 = 1 mm / 2.2²: 63.3 pF (tolerance: rounding of the doc value)
    c0 = EPSILON_0 * 4.7 * math.pi * 0.01**2 / (1e-3 / 2.2**2)
    assert dea.c0 == pytest.approx(c0, rel=1e-12)
    assert dea.c0 == pytest.approx(63.3e-12, rel=1e-3)
    v = np.linspace(0.0, 4400.0, 45)
    lr = dea.radial_stretch(v)
    qs = dea.quasi_static(v)
    # C = C0 lambda_r^4 exactly (same floating-point expression up to rounding)
    np.testing.assert_allclose(qs.capacitance, dea.c0 * lr**4, rtol=1e-12)
    np.testing.assert_allclose(qs.capacitance / dea.c0 - 1.0, lr**4 - 1.0, atol=1e-12)
    assert np.all(np.diff(lr) > 0)
    # seed range: tens of per cent of capacitance change at 4.4 kV
    assert 0.2 < qs.capacitance[-1] / dea.c0 - 1.0 < 0.8


def test_dea_stretch_solves_the_membrane_balance():
    dea = CircularDea()
    p = dea.p
    v = np.linspace(0.0, 4400.0, 12)
    lam = dea.radial_stretch(v) * p.prestretch
    eps = EPSILON_0 * p.relative_permittivity
    s_el = dea.nominal_stress(lam)
    s_pre = dea.nominal_stress(p.prestretch)
    resid = s_el - s_pre - eps * v**2 * lam**3 / p.thickness**2
    # residual relative to the elastic stress scale (the Newton polish gets ~1e-10)
    assert np.max(np.abs(resid)) / p.shear_modulus < 1e-8


def test_dea_neo_hookean_pull_in_matches_closed_form():
    # neo-Hookean equibiaxial dead load: V² = H² mu (lam - lam^-5 - s_p) / (eps lam³); its maximum
    p = CircularDeaParams(gent_limit=1e9)
    dea = CircularDea(p)
    eps = EPSILON_0 * p.relative_permittivity
    sp = p.prestretch - p.prestretch**-5

    def neg_v2(lam):
        return -(p.thickness**2 * p.shear_modulus * (lam - lam**-5 - sp) / (eps * lam**3))

    res = optimize.minimize_scalar(
        neg_v2, bounds=(p.prestretch, 6.0), method="bounded", options={"xatol": 1e-10}
    )
    # tolerance: grid spacing of the model's branch table near the peak
    assert dea.pull_in_voltage() == pytest.approx(math.sqrt(-res.fun), rel=2e-4)
    assert math.isinf(CircularDea().pull_in_voltage())  # Gent Jm = 120: monotone


def test_dea_force_is_coenergy_derivative():
    dea = CircularDea()
    v = 3000.0
    lr = float(dea.radial_stretch(v))
    r = dea.r0 * lr
    vol = math.pi * dea.r0**2 * dea.t0  # incompressible electrode volume

    def c_of_r(rr):
        return EPSILON_0 * dea.p.relative_permittivity * math.pi * rr**2 / (vol / (math.pi * rr**2))

    d = 1e-7
    f_fd = 0.5 * v**2 * (c_of_r(r + d) - c_of_r(r - d)) / (2 * d)
    assert float(dea.force(v)) == pytest.approx(f_fd, rel=1e-7)  # central difference error ~ (d/r)²


def test_dea_viscoelastic_lag():
    tau = 0.1
    dea = CircularDea(CircularDeaParams(viscous_time=tau))
    f = 0.5
    t = np.arange(0.0, 8.0, 1e-3)
    v = 2000.0 + 200.0 * np.sin(2 * np.pi * f * t)  # small signal around 2 kV
    r = dea.simulate(t, v)
    qs = dea.displacement(v)
    m = t >= 2.0
    lag = phase_of(t[m], qs[m], f) - phase_of(t[m], r.displacement[m], f)
    # first-order lag: atan(2 pi f tau) = 17.4 deg; tolerance 3 % for the small nonlinearity
    assert lag == pytest.approx(math.atan(2 * math.pi * f * tau), rel=0.03)


# ----------------------------------------------------------------------------- stretch sensor
def test_stretch_sensor_c_equals_c0_lambda():
    s = StretchSensor()
    c0 = EPSILON_0 * 2.8 * 0.04 * 0.01 / 500e-6
    assert s.c0 == pytest.approx(c0, rel=1e-12)
    ext = np.linspace(-0.02, 0.03, 51)
    lam = (0.065 + ext) / 0.04
    qs = s.quasi_static(0.0, ext)
    np.testing.assert_allclose(qs.capacitance, c0 * lam, rtol=1e-12)
    # relative change from the mounted (prestretched) state is linear in its own stretch
    lam_rel = (0.065 + ext) / 0.065
    np.testing.assert_allclose(
        qs.capacitance / s.capacitance(0.0, 0.0) - 1, lam_rel - 1, atol=1e-12
    )
    np.testing.assert_allclose(qs.displacement, ext, atol=1e-15)
    # neo-Hookean pull: zero at the unstretched length, positive when stretched
    assert float(s.force(0.0, -0.025)) == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(qs.force) > 0)


def test_stretch_sensor_has_no_lag():
    s = StretchSensor()
    t = np.arange(0.0, 2.0, 1e-3)
    ext = 10.125e-3 * np.sin(2 * np.pi * 3.0 * t) + 1.375e-3  # seed Fig. S5 drive, 3 Hz
    r = s.simulate(t, 0.0, ext)
    np.testing.assert_allclose(r.capacitance, s.capacitance(0.0, ext), rtol=1e-12)


# ----------------------------------------------------------------------------- HASEL geometry
@pytest.mark.parametrize("model", [PeanoHasel(), FoldedHasel()])
def test_hasel_volume_is_conserved_in_the_arc_geometry(model):
    p = model.p
    lenses = model._lenses
    for a in np.linspace(model.alpha0, model.alpha_max, 9):
        ell = float(model._geometry(np.array(a))[0])
        r = ell / (2 * a)
        half_chord = r * math.sin(a)
        # independent: integrate the two circular segments of the lens over the chord
        seg, _ = integrate.quad(
            lambda xi, r=r, a=a: math.sqrt(r * r - xi * xi) - r * math.cos(a),
            -half_chord,
            half_chord,
            epsabs=0,
            epsrel=1e-12,
        )
        volume = lenses * 2 * seg * p.pouch_width
        assert volume == pytest.approx(p.liquid_volume, rel=1e-9)
        # and the film is inextensible: zipped + arc length = unzipped lens length
        x = float(model.zipped_length(a))
        assert x + ell == pytest.approx(model._ell0, rel=1e-12)


def test_peano_length_is_zipped_plus_chord():
    act = PeanoHasel()
    a = np.linspace(act.alpha0, act.alpha_max, 7)
    ell = act._geometry(a)[0]
    x = act.zipped_length(a)
    chord = ell * np.sin(a) / a
    np.testing.assert_allclose(
        act.displacement_at(a), act.p.n_pouches * (act._h0 - (x + chord)), rtol=1e-12, atol=1e-15
    )


def test_open_gap_quadrature_matches_adaptive_quadrature():
    film = 2 * 12e-6 / 3.2
    for a, ell, u in [
        (0.45, 15.9e-3, 7e-3),
        (0.9, 12e-3, 3e-3),
        (1.5, 10.7e-3, 1.6e-3),
        (0.2, 15e-3, 7.5e-3),
    ]:
        r = ell / (2 * a)

        def f(uu, r=r, a=a):
            return 1.0 / (film + 2 * r * (math.cos(a - uu / r) - math.cos(a)) / 3.1)

        ref, _ = integrate.quad(
            f, 0.0, u, epsabs=0, epsrel=1e-12, limit=200, points=[1e-6, 1e-5, 1e-4]
        )
        assert float(open_gap_integral(a, ell, u, film, 3.1)) == pytest.approx(ref, rel=1e-8)


# ----------------------------------------------------------------------------- HASEL quasi-static
@pytest.mark.parametrize(
    "model,load", [(PeanoHasel(), W200), (FoldedHasel(), W150), (PeanoHasel(), 0.3)]
)
def test_capacitance_monotone_in_voltage_until_full_zipping(model, load):
    v = np.linspace(0.0, 12_000.0, 1201)
    qs = model.quasi_static(v, load)
    c, x = qs.capacitance, qs.displacement
    assert np.all(np.diff(c) >= -1e-18)  # never decreases (1e-18 F: rounding)
    moving = (x > 0) & (x < model.stroke * (1 - 1e-9))
    i = np.flatnonzero(moving)
    assert i.size > 50
    assert np.all(np.diff(c[i[0] : i[-1] + 1]) > 0)  # strictly increasing while zipping
    # displacement follows capacitance one-to-one (the self-sensing premise)
    assert np.all(np.diff(x) >= -1e-15)


def test_kellaris_closed_form_equals_energy_method():
    act = PeanoHasel(PeanoHaselParams(unzipped_in_force=False))
    a = np.linspace(act.alpha0, act.alpha_max - 1e-6, 200)
    v = 4000.0
    # the generic energy-method expression (1/2) dC/dalpha / (d out/d alpha) vs the closed form
    np.testing.assert_allclose(act.force_factor(a) * v**2, act.kellaris_force(v, a), rtol=1e-10)


def _peano_path(act: PeanoHasel, x: float) -> float:
    """Lens angle for zipped length x, by root-finding on the constant volume (independent)."""
    area = act.p.liquid_volume / act.p.pouch_width
    ell = act.p.pouch_length - x
    return optimize.brentq(
        lambda a: ell**2 * lens_area_factor(a, math) - area,
        1e-6,
        math.pi / 2,
        xtol=1e-15,
        rtol=1e-15,
    )


def test_force_equals_finite_difference_of_coenergy_zipped_model():
    act = PeanoHasel(PeanoHaselParams(unzipped_in_force=False))
    p = act.p
    v = 5000.0
    n = p.n_pouches
    kc = n * EPSILON_0 * p.film_permittivity * p.electrode_width / (2 * p.film_thickness)

    def state(x):
        a = _peano_path(act, x)
        ell = p.pouch_length - x
        h = x + ell * math.sin(a) / a
        return a, kc * x, n * (act._h0 - h)  # alpha, C_zip, output

    for x in [0.3e-3, 1e-3, 2.5e-3, 4e-3, 5e-3]:
        d = 1e-8
        _, c1, y1 = state(x - d)
        a, _, _ = state(x)
        _, c2, y2 = state(x + d)
        f_fd = 0.5 * v**2 * (c2 - c1) / (y2 - y1)  # d(W*)/d(out) at constant V
        # tolerance: central differences with brentq at 1e-15
        assert float(act.kellaris_force(v, a)) == pytest.approx(f_fd, rel=1e-6)
        assert float(act.force_factor(a)) * v**2 == pytest.approx(f_fd, rel=1e-6)


@pytest.mark.parametrize("model", [PeanoHasel(), FoldedHasel()])
def test_force_equals_finite_difference_of_coenergy_whole_capacitance(model):
    """Default (self-consistent) model: F = d(C V²/2)/d(out) with the *sensed* C."""
    v = 5000.0
    a = np.linspace(model.alpha0 + 0.02, model.alpha_max - 0.02, 7)
    d = 1e-6
    c2, c1 = model.capacitance_at(a + d), model.capacitance_at(a - d)  # exact quadrature
    y2, y1 = model.displacement_at(a + d), model.displacement_at(a - d)
    f_fd = 0.5 * v**2 * (c2 - c1) / (y2 - y1)
    # tolerance 1e-4: the model interpolates a tabulated derivative (8193 points)
    np.testing.assert_allclose(model.force_factor(a) * v**2, f_fd, rtol=1e-4)


@pytest.mark.parametrize("model,load", [(PeanoHasel(), W200), (FoldedHasel(), W150)])
def test_equilibrium_minimises_the_potential(model, load):
    """Independent of any derivative: at constant V the equilibrium minimises -C V²/2 + F out."""
    for v in [3500.0, 5000.0, 6000.0]:
        a_eq = float(model.equilibrium_alpha(v, load))
        grid = np.linspace(model.alpha0, model.alpha_max, 20001)
        pot = -0.5 * model.capacitance_at(grid) * v**2 + load * model.displacement_at(grid)
        a_min = grid[np.argmin(pot)]
        assert a_eq == pytest.approx(a_min, abs=2 * (grid[1] - grid[0]))


@pytest.mark.parametrize(
    "model", [PeanoHasel(), FoldedHasel(), PeanoHasel(PeanoHaselParams(unzipped_in_force=False))]
)
def test_zero_force_at_full_zipping_and_blocking_at_zero_strain(model):
    v = 5000.0
    f_block = float(model.blocking_force(v))
    # blocking: the isometric force at zero strain is the finite blocking force
    assert float(model.force_stroke(v, 0.0)) == pytest.approx(f_block, rel=1e-9)
    # a load just above it is not lifted, just below it is (by a little)
    above = model.quasi_static(v, 1.001 * f_block)
    below = model.quasi_static(v, 0.99 * f_block)
    assert float(above.displacement) == 0.0
    assert float(above.force) == pytest.approx(f_block, rel=1e-9)
    assert 0.0 < float(below.displacement) < 0.05 * model.stroke
    # full zipping: no force left
    assert float(model.force_stroke(v, model.stroke)) == 0.0
    free = model.quasi_static(v, 0.0)
    assert float(free.displacement) == pytest.approx(model.stroke, rel=1e-12)
    assert float(free.force) == 0.0
    # force-stroke curve decreases from blocking to zero
    d = np.linspace(0.0, model.stroke, 200)
    fs = model.force_stroke(v, d)
    assert np.all(np.diff(fs) <= 1e-12)
    assert fs[0] == pytest.approx(f_block, rel=1e-9) and fs[-1] == 0.0


@pytest.mark.parametrize("model", [PeanoHasel(), FoldedHasel()])
def test_self_consistent_force_vanishes_continuously_at_full_zipping(model):
    # circular limit (Peano) or electrode end (folded): the force tends to zero, no jump
    phi0 = float(model.force_factor(model.alpha0))
    near = model.force_factor(model.alpha_max - np.array([1e-2, 1e-3, 1e-4]))
    assert np.all(np.diff(near) < 0)
    assert near[-1] < 0.01 * phi0


def test_zero_force_at_full_zipping_is_continuous_for_the_circular_limit():
    act = PeanoHasel(PeanoHaselParams(unzipped_in_force=False))
    assert act.limit == "circular cross-section"
    a = np.array([math.pi / 2 - 1e-3, math.pi / 2 - 1e-6])
    f = act.kellaris_force(5000.0, a)
    assert f[1] < f[0] < 1e-2 * float(act.blocking_force(5000.0))


def test_peano_numbers_land_in_the_seed_ranges():
    act = PeanoHasel()
    qs = act.quasi_static(np.array([0.0, 1000.0, 6000.0]), W200)
    c0, c6 = qs.capacitance[0], qs.capacitance[-1]
    assert 40e-12 < c0 < 200e-12  # unzipped: open-gap capacitance only
    assert 1e-9 < c6 < 3e-9  # zipped: nF, so ≈100 pF p-p noise is a few per cent of the range
    assert 3e-3 < qs.displacement[-1] < 15e-3  # "a few mm to ~10 mm" at 200 g, 6 kV
    v_act = math.sqrt(W200 / float(act.force_factor(act.alpha0)))
    assert 1000.0 < v_act < 4000.0  # activation under 200 g


# ----------------------------------------------------------------------------- HASEL dynamics
@pytest.mark.parametrize(
    "model,load,v_on", [(PeanoHasel(), W200, 6000.0), (FoldedHasel(), W150, 6000.0)]
)
def test_activation_faster_than_relaxation(model, load, v_on):
    rise, fall, r = step_response(model, v_on, load)
    # seed: fast electrostatic zipping, slower viscous return flow
    assert 0.005 < rise < 0.2
    assert fall > 1.3 * rise
    # and the step settles to the quasi-static value
    assert r.displacement[9999] == pytest.approx(float(model.displacement(v_on, load)), rel=1e-3)


def test_dynamics_tend_to_quasi_static_for_slow_drive():
    act = PeanoHasel()
    t = np.arange(0.0, 40.0, 2e-3)
    v = 3500.0 + 2500.0 * np.sin(2 * np.pi * 0.025 * t)
    r = act.simulate(t, v, W200)
    qs = act.quasi_static(v, W200)
    # at 0.025 Hz the lag is ~0.3 deg: within 2 % of the displacement range
    assert np.max(np.abs(r.displacement - qs.displacement)) < 0.02 * np.ptp(qs.displacement)
    assert np.max(np.abs(r.capacitance - qs.capacitance)) < 0.02 * np.ptp(qs.capacitance)


def test_lag_grows_with_drive_frequency():
    act = PeanoHasel()
    al = np.linspace(act.alpha0, act.alpha_max, 4000)
    c_tab, y_tab = act.capacitance_at(al), act.displacement_at(al)
    lag_vs_c, lag_vs_v = [], []
    freqs = [0.5, 1.0, 2.0, 5.0]
    for f in freqs:
        t = np.arange(0.0, 4.0 / f, 1.0 / 4000.0)
        v = 3500.0 + 2500.0 * np.sin(2 * np.pi * f * t)  # seed Fig. 3h drive
        r = act.simulate(t, v, W200)
        m = t >= 1.0 / f
        y_from_c = np.interp(r.capacitance, c_tab, y_tab)  # what a static calibration estimates
        y_qs = act.displacement(v, W200)
        lag_vs_c.append(phase_of(t[m], y_from_c[m], f) - phase_of(t[m], r.displacement[m], f))
        lag_vs_v.append(phase_of(t[m], y_qs[m], f) - phase_of(t[m], r.displacement[m], f))
    assert np.all(np.diff(lag_vs_c) > 0) and np.all(np.diff(lag_vs_v) > 0)
    # the estimate-vs-true lag is the hydraulic first-order lag atan(2 pi f tau_h), 5 % tolerance
    np.testing.assert_allclose(
        lag_vs_c, np.arctan(2 * np.pi * np.array(freqs) * act.p.hydraulic_lag), rtol=0.05
    )
    assert (
        math.degrees(lag_vs_c[1]) < 10.0 < math.degrees(lag_vs_c[-1])
    )  # small at 1 Hz, large at 5 Hz


def test_block_size_does_not_change_the_result():
    act = PeanoHasel()
    fs = 40_000.0
    t = np.arange(0.0, 0.5, 1 / fs)
    v = 3500.0 + 2500.0 * np.sin(2 * np.pi * 2.0 * t) + 12.0 * np.sin(2 * np.pi * 1000.0 * t)
    ref_state = act.initial_state(v[0], W200)
    _, c_ref, x_ref = act.step(ref_state, v, W200, 1 / fs)
    for block in (1, 7, 400, 1601):
        st = ref_state
        cs, xs = [], []
        for i in range(0, v.size, block):
            st, c, x = act.step(st, v[i : i + block], W200, 1 / fs)
            cs.append(np.atleast_1d(c))
            xs.append(np.atleast_1d(x))
        # chunk boundaries move with the block boundaries: agreement to 0.5 % of the range
        assert np.max(np.abs(np.concatenate(xs) - x_ref)) < 5e-3 * np.ptp(x_ref)
        assert np.max(np.abs(np.concatenate(cs) - c_ref)) < 5e-3 * np.ptp(c_ref)
    # a 90 Hz control loop stepping one sample at a time (dt > max_step: subdivided) ...
    per = 444  # 40 kHz samples per loop period (90.09 Hz)
    nl = v.size // per
    vl = 3500.0 + 2500.0 * np.sin(2 * np.pi * 2.0 * np.arange(nl) * per / fs)
    st = ref_state
    xl = []
    for vk in vl:
        st, _, x = act.step(st, vk, W200, per / fs)
        xl.append(x)
    # ... equals the 40 kHz block run of the same zero-order-hold drive (0.5 % of range)
    _, _, x_zoh = act.step(ref_state, np.repeat(vl, per), W200, 1 / fs)
    assert np.max(np.abs(np.array(xl) - x_zoh[per - 1 :: per])) < 5e-3 * np.ptp(x_zoh)


def test_charge_retention_gives_relaxation_near_1kV_and_reactivation_at_0kV():
    # seed Fig. 5: 0.05 Hz trapezoid 0 -> 5.5 kV; 20 g on the actuator
    # light-load damping (the arm's actuator): relaxation under 20 g is quick enough
    light = dict(damping_activation=1.0, damping_relaxation=2.5, max_step=1e-3)
    act = PeanoHasel(PeanoHaselParams(retention_gain=0.35, retention_time=40.0, **light))
    fresh = PeanoHasel(PeanoHaselParams(**light))
    period = 20.0
    t = np.arange(0.0, 5 * period, 5e-3)
    ph = t % period
    v = np.interp(ph, [0, 10, 14, 18, 20], [0, 5500, 5500, 0, 0])
    r = act.simulate(t, v, W20, state=act.initial_state(0.0, W20))
    last = t >= 4 * period
    c, vv, phl = r.capacitance[last], v[last], ph[last]
    down = (phl >= 14) & (phl <= 18)
    c_min = c[down].min()
    near_1kv = down & (np.abs(vv - 1000.0) < 100.0)
    at_0kv = phl > 19.0
    # fully relaxed (lowest capacitance) around 1 kV on the way down ...
    assert np.all(c[near_1kv] <= c_min * (1 + 1e-6))
    # ... and slightly re-activated at 0 kV: higher capacitance, a little contraction
    assert c[at_0kv].mean() > 1.2 * c_min
    assert 0.0 < r.displacement[last][at_0kv].mean() < 0.2 * np.ptp(r.displacement[last])
    # without retention, 0 kV is fully relaxed
    r0 = fresh.simulate(t, v, W20)
    assert r0.capacitance[last][at_0kv].mean() == pytest.approx(
        float(fresh.capacitance(0.0, W20)), rel=1e-9
    )


# ----------------------------------------------------------------------------- arm
def test_arm_inverse_map_round_trips():
    arm = HaselArm()
    y = np.linspace(0.5e-3, 0.95 * arm.stroke, 60)
    v = arm.voltage_for_displacement(y, W20)
    assert np.all(np.diff(v) > 0)
    np.testing.assert_allclose(
        arm.displacement(v, W20), y, rtol=0, atol=1e-8
    )  # bisection to 1e-8 m
    # the seed's working range (Fig. 7d references 4-24 mm) sits well inside 0-6 kV
    v4, v24 = arm.voltage_for_displacement([4e-3, 24e-3], W20)
    assert 500.0 < v4 < v24 < 6000.0
    lo, hi = arm.displacement_range(1000.0, 5500.0, W20)  # seed Fig. 7: 3.25 kV ± 2.25 kV
    assert lo < 4e-3 and hi > 24e-3


def test_arm_step_times_are_realistic_and_asymmetric():
    arm = HaselArm()
    v4, v16, v24 = arm.voltage_for_displacement([4e-3, 16e-3, 24e-3], W20)
    fs = 2000.0
    t = np.arange(0.0, 8.0, 1 / fs)
    v = np.select([t < 2, t < 4, t < 6], [v16, v24, v16], v4)
    r = arm.simulate(t, v, W20, state=arm.initial_state(v4, W20))
    seg = [(0, 2), (2, 4), (4, 6), (6, 8)]
    times = []
    for a, b in seg:
        m = (t >= a) & (t < b)
        times.append(rise_fall_10_90(t[m], r.displacement[m]))
        assert r.displacement[m][-1] == pytest.approx(
            [16e-3, 24e-3, 16e-3, 4e-3][len(times) - 1], abs=1e-5
        )
    rise_4_16, rise_16_24, fall_24_16, fall_16_4 = times
    # open loop: rises of tens of ms, falls several times slower (seed closed loop: rise
    # 100-267 ms, fall 120-340 ms; a PID loop cannot fall faster than the passive plant)
    assert 0.03 < rise_4_16 < 0.25 and 0.03 < rise_16_24 < 0.25
    assert fall_24_16 > 1.5 * rise_16_24 and fall_16_4 > 1.5 * rise_4_16
    assert fall_16_4 < 0.6


@pytest.mark.parametrize(
    "model,v,load",
    [
        (CircularDea(), 3000.0, 0.0),
        (StretchSensor(), 0.0, 5e-3),
        (PeanoHasel(), 5000.0, W200),
        (FoldedHasel(), 5000.0, W150),
        (HaselArm(), 3000.0, W20),
    ],
)
def test_state_force_matches_quasi_static_at_rest(model, v, load):
    st = model.initial_state(v, load)
    # tables (8193 points) vs exact quasi-static: 1e-5
    assert model.state_force(st, v) == pytest.approx(float(model.force(v, load)), rel=1e-5)
    c, x = model.observe(st)
    assert c == pytest.approx(float(model.capacitance(v, load)), rel=1e-5)
    assert x == pytest.approx(float(model.displacement(v, load)), rel=1e-5, abs=1e-12)


@pytest.mark.parametrize("cls", PARAM_CLASSES + [HaselArmParams])
def test_every_parameter_is_documented(cls):
    doc = cls.__doc__ or ""
    for f in dataclasses.fields(cls):
        assert f"{f.name} :" in doc, f"{cls.__name__}.{f.name} is not documented"


def test_load_given_per_sample_equals_constant_load():
    act = PeanoHasel()
    v = 3500.0 + 2500.0 * np.sin(2 * np.pi * 2.0 * np.arange(4003) / 40_000.0)
    st = act.initial_state(v[0], W200)
    s1, c1, x1 = act.step(st, v, W200, 1 / 40_000.0)
    s2, c2, x2 = act.step(st, v, np.full(v.size, W200), 1 / 40_000.0)
    s3, c3, x3 = act.step(st, v, np.array([W200]), 1 / 40_000.0)
    np.testing.assert_allclose(c2, c1, rtol=1e-12)
    np.testing.assert_allclose(x2, x1, rtol=1e-12)
    np.testing.assert_allclose(c3, c1, rtol=1e-12)
    assert s1 == pytest.approx(s2) and s1 == pytest.approx(s3)
    with pytest.raises(ValueError, match="load"):
        act.step(st, v, math.nan, 1 / 40_000.0)
