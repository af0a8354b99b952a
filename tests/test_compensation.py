"""Fixture calibration from reference capacitors (selfsense.compensation)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from selfsense import Circuit, Supply, forward, solve_capacitance
from selfsense.compensation import FixtureCalibration, fit_fixture

F = 1e3
NOMINAL_C = Circuit(rm=31.1e3, ct=220e-12)
NOMINAL_S = Supply.authors_firmware()
C_REF = np.array([96, 150, 220, 330, 470, 680, 1000, 1259]) * 1e-12  # the authors' range
TRUE_C = Circuit(rm=31.1e3, ct=250e-12)
TRUE_S = Supply(rps=4.7e3, rpp=6.4e9, cf=2.2e-9)


def readings(c, k=1.0, circuit=TRUE_C, supply=TRUE_S, noise=0.0, rng=None):
    """(vnet, vm) a board with the true parasitics and a residual Vm-channel gain k returns."""
    vm = k * 12.0 * forward(c, circuit, supply, F, 1.0).vm
    if noise:
        vm = vm * (
            1
            + noise
            * (rng.standard_normal(vm.shape) + 1j * rng.standard_normal(vm.shape))
            / math.sqrt(2)
        )
    return np.full(vm.shape, 12.0 + 0j), vm


def test_recovers_known_parasitics_from_noise_free_readings():
    k = 0.93 * np.exp(1j * math.radians(1.5))
    vnet, vm = readings(C_REF, k)
    nominal_err = solve_capacitance(vnet, vm, NOMINAL_C, NOMINAL_S, F) / C_REF - 1
    assert np.abs(nominal_err).max() > 0.15  # the uncalibrated board is 20 % off
    cal = fit_fixture(C_REF, vnet, vm, NOMINAL_C, NOMINAL_S, F)
    p = cal.parameters()
    assert p["ct"] == pytest.approx(250e-12, rel=1e-8)
    assert p["cf"] == pytest.approx(2.2e-9, rel=1e-8)
    assert p["rps"] == pytest.approx(4.7e3, rel=1e-6)
    assert p["gain"] == pytest.approx(0.93, rel=1e-9)
    assert p["phase"] == pytest.approx(math.radians(1.5), abs=1e-10)
    assert cal.rms_residual < 1e-12
    # Capacitors not in the calibration set are read exactly.
    c_new = np.array([120e-12, 800e-12, 1.1e-9])
    vn2, vm2 = readings(c_new, k)
    assert np.abs(cal.solve(vn2, vm2) / c_new - 1).max() < 1e-9


def test_noisy_readings_calibrate_ca_to_better_than_0p3_percent():
    """0.05 % complex noise on each reading: the corrected Ca error of fresh readings drops
    from ~20 % to below 0.3 %, and the reported standard errors cover the parameter errors."""
    rng = np.random.default_rng(4)
    k = 0.93 * np.exp(1j * math.radians(1.5))
    c_cal = np.repeat(C_REF, 4)  # each reference measured four times
    vnet, vm = readings(c_cal, k, noise=5e-4, rng=rng)
    cal = fit_fixture(c_cal, vnet, vm, NOMINAL_C, NOMINAL_S, F)
    for name, truth in (("ct", 250e-12), ("cf", 2.2e-9), ("gain", 0.93)):
        assert abs(cal.shared[name] - truth) < 5 * cal.std[name] + 1e-12 * truth
    c_new = np.geomspace(100e-12, 1.2e-9, 7)
    vn2, vm2 = readings(c_new, k, noise=5e-4, rng=rng)
    before = np.abs(solve_capacitance(vn2, vm2, NOMINAL_C, NOMINAL_S, F) / c_new - 1).max()
    after = np.abs(cal.solve(vn2, vm2) / c_new - 1).max()
    assert before > 0.15 and after < 3e-3, (before, after)


def hv_gain(hv):
    """Synthetic HV-dependent Vm-channel error: the reading falls as the C80 output rises."""
    return (0.99 - 0.03 * hv) * np.exp(-1j * math.radians(1.0) * hv)


def test_hv_dependent_gain_error_is_calibrated_out():
    levels = np.array([0.8, 2.0, 3.2, 4.5])  # EMCO C80 control volts
    c_cal = np.tile(C_REF, levels.size)
    hv = np.repeat(levels, C_REF.size)
    vnet = np.full(c_cal.size, 12.0 + 0j)
    vm = np.empty(c_cal.size, complex)
    for lv in levels:
        sel = hv == lv
        vnet[sel], vm[sel] = readings(
            c_cal[sel], hv_gain(lv), circuit=Circuit(rm=31.1e3, ct=225e-12), supply=NOMINAL_S
        )
    err = solve_capacitance(vnet, vm, NOMINAL_C, NOMINAL_S, F) / c_cal - 1
    # Like the authors' board: several % low at the lowest level, over 20 % at the highest.
    assert -0.12 < err[hv == 0.8].max() < -0.03 and err[hv == 4.5].min() < -0.2
    cal = fit_fixture(c_cal, vnet, vm, NOMINAL_C, NOMINAL_S, F, hv=hv, fit=("ct", "gain", "phase"))
    assert cal.hv == list(levels) and set(cal.per_level) == {"gain", "phase"}
    assert np.allclose(cal.per_level["gain"], np.abs(hv_gain(levels)), rtol=1e-9)
    assert cal.shared["ct"] == pytest.approx(225e-12, rel=1e-9)
    # At the calibrated levels the correction is exact; between them (linear interpolation
    # of log-gain and phase) better than 0.1 %.
    for lv in (0.8, 2.0, 3.2, 4.5, 1.4, 2.6, 3.85):
        vn2, vm2 = readings(
            C_REF, hv_gain(lv), circuit=Circuit(rm=31.1e3, ct=225e-12), supply=NOMINAL_S
        )
        e = np.abs(cal.solve(vn2, vm2, hv=lv) / C_REF - 1).max()
        assert e < (1e-9 if lv in levels else 1e-3), (lv, e)
    with pytest.raises(ValueError, match="hv"):
        cal.solve(vn2, vm2)


def test_json_round_trip(tmp_path):
    k = 0.97 * np.exp(1j * 0.01)
    vnet, vm = readings(C_REF, k)
    cal = fit_fixture(C_REF, vnet, vm, NOMINAL_C, NOMINAL_S, F, hv=np.repeat([1.0, 2.0], 4))
    path = tmp_path / "cal.json"
    cal.save(path)
    back = FixtureCalibration.load(path)
    assert back == cal
    assert np.array_equal(back.solve(vnet[:2], vm[:2], hv=1.5), cal.solve(vnet[:2], vm[:2], hv=1.5))
    with pytest.raises(ValueError, match="format"):
        FixtureCalibration.from_json('{"format": "other"}')


def test_bad_input():
    vnet, vm = readings(C_REF[:2])
    with pytest.raises(ValueError, match="unknowns"):
        fit_fixture(C_REF[:2], vnet, vm, NOMINAL_C, NOMINAL_S, F)
    with pytest.raises(ValueError, match="unknown parameter"):
        fit_fixture(C_REF[:2], vnet, vm, NOMINAL_C, NOMINAL_S, F, fit=("ct", "zsup"))
    with pytest.raises(ValueError, match="length"):
        fit_fixture(C_REF, vnet, vm, NOMINAL_C, NOMINAL_S, F)


# ---------------------------------------------------------------- bilinear (model-free)

from selfsense.compensation import BilinearCalibration, fit_bilinear  # noqa: E402


def test_bilinear_compensation_is_exact_for_any_linear_parasitics():
    """Wrong Ct, Cf, Rps, chain gain and phase, plus a 15 pF stray across the transducer
    (which the physical five-parameter model cannot represent exactly): the bilinear map
    fitted on the eight references reads fresh capacitors to 1e-9."""
    k = 0.93 * np.exp(1j * math.radians(1.5))
    stray = 15e-12
    vnet, vm = readings(C_REF + stray, k)
    bil = fit_bilinear(C_REF, vnet, vm, NOMINAL_C, NOMINAL_S, F)
    assert bil.rms_residual < 1e-12
    c_new = np.array([120e-12, 800e-12, 1.1e-9])
    vn2, vm2 = readings(c_new + stray, k)
    assert np.abs(bil.solve(vn2, vm2) / c_new - 1).max() < 1e-9
    phys = fit_fixture(C_REF, vnet, vm, NOMINAL_C, NOMINAL_S, F)
    assert phys.rms_residual > 1e-7  # only approximately representable by (ct, cf, rps, K)
    # JSON round trip
    back = BilinearCalibration.from_json(bil.to_json())
    assert back == bil and np.array_equal(back.solve(vn2, vm2), bil.solve(vn2, vm2))


def test_bilinear_per_hv_level():
    levels = np.array([0.8, 2.0, 3.2, 4.5])
    c_cal = np.tile(C_REF, levels.size)
    hv = np.repeat(levels, C_REF.size)
    vnet = np.full(c_cal.size, 12.0 + 0j)
    vm = np.empty(c_cal.size, complex)
    for lv in levels:
        sel = hv == lv
        vnet[sel], vm[sel] = readings(c_cal[sel], hv_gain(lv))
    bil = fit_bilinear(c_cal, vnet, vm, NOMINAL_C, NOMINAL_S, F, hv=hv)
    for lv in (0.8, 4.5, 1.4, 3.85):
        vn2, vm2 = readings(C_REF, hv_gain(lv))
        e = np.abs(bil.solve(vn2, vm2, hv=lv) / C_REF - 1).max()
        assert e < (1e-9 if lv in levels else 2e-3), (lv, e)
    with pytest.raises(ValueError, match="at least 3"):
        fit_bilinear(C_REF[:2], vnet[:2], vm[:2], NOMINAL_C, NOMINAL_S, F)
