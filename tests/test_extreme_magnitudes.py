"""Absurd but valid magnitudes: configurations that validate must not
compute garbage.

Every parameter of the network, the supply, the sensing frequency, the measurement chain
and the calibration maps is drawn log-uniformly over 1e-300 .. 1e300 (hypothesis), and
each public solver / forward / identify / chain / calibration / pipeline entry point is
called on it. The contract, for every call:

* a ``SelfsenseError`` naming the parameter at fault (a configuration that no input can
  answer finitely, or a finite input whose result is beyond the float64 range), or
* a result whose every NaN is explained by a status, and nothing infinite that should be
  finite: the forward model's phasors are finite and bounded by ``|vnet|`` (voltages) and
  ``|vnet|/rm`` (currents), an ``Ok`` solve has a positive finite ``Ca``.

The regression tests of the individual fixes are in the core (``cargo test -p
selfsense-core``: ``forward_is_finite_for_networks_of_any_magnitude``,
``solver_refuses_constants_beyond_the_float_range``,
``measurements_of_any_magnitude_solve_alike``, ``overflowing_values_are_nan_and_named``,
``deembedding_through_an_underflowed_response_is_finite``) and at the end of this file.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from selfsense import Circuit, SelfsenseError, Supply, forward, solve_capacitance, solve_condition
from selfsense._core import CalibrationMap
from selfsense.calibration import Calibration
from selfsense.chain import Adc, Chain
from selfsense.identify import identify, identify_impedance
from selfsense.pipeline import build_pipeline, records

# log-uniform over 1e-300 .. 1e300; a physical value half of the time so that absurd and
# ordinary fields meet in one configuration
_EXP = st.floats(-300.0, 300.0, allow_nan=False)


def wide(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.one_of(
        _EXP.map(lambda e: 10.0**e),
        st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e),
    )


def signed(s: st.SearchStrategy[float]) -> st.SearchStrategy[float]:
    return st.tuples(s, st.booleans()).map(lambda t: -t[0] if t[1] else t[0])


circuits = st.builds(
    Circuit,
    rm=wide(1.0, 1e9),
    ct=wide(1e-15, 1e-6),
    rs=st.one_of(st.just(0.0), wide(1e-3, 1e7)),
    rp=st.one_of(st.none(), wide(1e3, 1e15)),
)
supplies = st.builds(
    Supply,
    rps=st.one_of(st.just(0.0), wide(1e-3, 1e6)),
    rpp=st.one_of(st.just(math.inf), wide(1e3, 1e13)),
    cf=wide(1e-12, 1e-5),
)
freqs = wide(1.0, 1e8)
CONFIG = {"rm", "ct", "rps", "rpp", "cf", "f", "vnet"}


def named(err: BaseException, params: set[str]) -> bool:
    return any(
        re.search(rf"(?<![A-Za-z0-9_]){re.escape(p)}(?![A-Za-z0-9_])", str(err)) for p in params
    )


def check_solution(sol, what: str) -> None:
    ok = np.asarray(sol.status) == 0
    ca, rs, rp, td = (np.asarray(v) for v in (sol.ca, sol.rs, sol.rp, sol.tan_delta))
    assert np.all(np.isfinite(ca[ok]) & (ca[ok] > 0)), f"{what}: Ok with ca {ca[ok]}"
    assert np.all(np.isfinite(rs[ok])), f"{what}: Ok with rs {rs[ok]}"
    assert not np.isnan(rp[ok]).any() and not np.isnan(td[ok]).any(), (
        f"{what}: Ok with NaN rp/tan_delta"
    )
    for v in (ca, rs, rp, td):
        assert np.isnan(v[~ok]).all(), f"{what}: a failed element carries a number"


@given(
    circuit=circuits,
    supply=supplies,
    f=freqs,
    ca=st.lists(wide(1e-13, 1e-6), min_size=1, max_size=4),
    vnet=wide(1e-3, 1e3),
)
def test_forward_is_finite_and_bounded_or_named(circuit, supply, f, ca, vnet):
    what = f"forward({ca}, {circuit}, {supply}, f={f}, vnet={vnet})"
    try:
        r = forward(np.array(ca), circuit, supply, f, vnet)
    except SelfsenseError as e:
        assert named(e, {"vnet", "f"}), f"{what}: {e}"
        # refused only where |vnet|/rm or 2*pi*f is beyond the float range
        assert vnet / circuit.rm > 1e307 or 2 * math.pi * f > 1e307, f"{what}: {e}"
        return
    for name in ("vm", "vj", "va", "vo"):
        v = getattr(r, name)
        assert np.all(np.isfinite(v)), f"{what}: {name} = {v}"
        assert np.all(np.abs(v) <= vnet * (1 + 1e-12)), f"{what}: |{name}| > |vnet|"
    for name in ("im", "it", "ia"):
        i = getattr(r, name)
        assert np.all(np.isfinite(i)), f"{what}: {name} = {i}"
        assert np.all(np.abs(i) <= vnet / circuit.rm * (1 + 1e-12)), f"{what}: |{name}| > |vnet|/rm"
    np.testing.assert_allclose(r.vm + r.vj, vnet, rtol=1e-12, atol=0)


@given(
    circuit=circuits,
    supply=supplies,
    f=freqs,
    ca=st.lists(wide(1e-13, 1e-6), min_size=1, max_size=4),
)
def test_solve_condition_is_at_least_one_or_infinite(circuit, supply, f, ca):
    try:
        kappa = solve_condition(ca, circuit, supply, f)
    except SelfsenseError as e:
        assert named(e, {"f"}), str(e)
        return
    assert np.all(kappa >= 1 - 1e-12), f"{circuit} {supply} f={f} ca={ca}: kappa {kappa}"


METHODS = [
    ("phasor", "rs"),
    ("phasor", "rp"),
    ("a1_exact", "rs"),
    ("a1", "rs"),
    ("a1_printed", "rs"),
]


@given(
    circuit=circuits,
    supply=supplies,
    f=freqs,
    ca=wide(1e-13, 1e-6),
    scale=st.integers(-1000, 1000),
    noise=st.floats(-1e-3, 1e-3),
    m=st.sampled_from(METHODS),
)
def test_solves_keep_their_status_contract(circuit, supply, f, ca, scale, noise, m):
    method, estimate = m
    what = f"{method}/{estimate} {circuit} {supply} f={f} ca={ca}"
    try:
        vm = complex(forward(ca, circuit, supply, f, 12.0).vm)
    except SelfsenseError:
        vm = 6.0 + 1j
    g = math.ldexp(1.0, scale)  # any magnitude of measurement
    vnet, vm = np.array([12.0 * g + 0j]), np.array([vm * (1 + noise) * g, vm * g, 0.5 * g])
    try:
        sol = solve_capacitance(
            vnet, vm, circuit, supply, f, method=method, full=True, estimate=estimate
        )
    except SelfsenseError as e:
        assert named(e, CONFIG), f"{what}: {e}"
        return
    check_solution(sol, what)
    # every solve depends on vm/vnet only: the unscaled measurement gives the same result
    ref = solve_capacitance(
        vnet / g, vm / g, circuit, supply, f, method=method, full=True, estimate=estimate
    )
    # the kernel that reruns an out-of-range element (scaled) rounds a few operations
    # differently from the plain one: a few ulps, times the solve's error amplification
    # (kappa; with estimate="rp" also tan delta, the loss's share of the admittance)
    try:
        kappa = float(np.asarray(solve_condition(ca, circuit, supply, f)).reshape(-1)[0])
    except SelfsenseError:
        kappa = math.inf
    td = np.abs(np.asarray(ref.tan_delta)[:2])
    if estimate == "rp":
        kappa *= 1 + float(np.nanmax(np.append(td, 0.0)))
    both = np.abs(vm) / g > 1e-290  # no element that the scaling pushed into subnormals
    if kappa < 1e12:  # beyond, no digit of Ca is reliable anyway
        np.testing.assert_array_equal(np.asarray(sol.status)[both], np.asarray(ref.status)[both])
        rtol = max(1e-15, 20 * 2.2e-16 * kappa)
        np.testing.assert_allclose(
            np.asarray(sol.ca)[both], np.asarray(ref.ca)[both], rtol=rtol, atol=0
        )
    # scalar mode: an error naming the measurement, or the array's element 0
    try:
        s0 = solve_capacitance(
            complex(vnet[0]), complex(vm[0]), circuit, supply, f, method=method, estimate=estimate
        )
    except SelfsenseError as e:
        assert named(e, {"vnet", "vm"}) and sol.status[0] != 0, f"{what}: {e}"
    else:
        assert sol.status[0] == 0 and s0 == sol.ca[0]


@given(
    f=st.lists(freqs, min_size=2, max_size=4, unique=True),
    rs=wide(1e-3, 1e6),
    ca=wide(1e-13, 1e-6),
    g=st.one_of(st.just(0.0), wide(1e-12, 1e-3)),
)
def test_identify_impedance_keeps_its_status_contract(f, rs, ca, g):
    fa = np.array(f)
    with np.errstate(all="ignore"):
        zt = rs + 1 / (g + 2j * np.pi * fa * ca)
    zt = np.where(np.isfinite(zt), zt, 1.0 - 1e3j)
    try:
        r = identify_impedance(fa, zt)
    except SelfsenseError as e:
        assert named(e, {"f", "tones"}), str(e)
        return
    ok = r.status == 0
    assert np.all(np.isfinite(r.rs[ok]) & np.isfinite(r.g[ok]) & np.isfinite(r.chi2[ok]))
    assert np.all((r.ca[ok] > 0) & np.isfinite(r.ca[ok]))
    assert np.all(np.isfinite(r.cov[ok]))
    assert np.isnan(r.ca[~ok]).all() and np.isnan(r.rs[~ok]).all()


@given(
    circuit=circuits,
    supply=supplies,
    f=st.lists(freqs, min_size=2, max_size=3, unique=True),
    ca=wide(1e-13, 1e-6),
    scale=st.integers(-900, 900),
)
def test_identify_from_phasors_keeps_its_status_contract(circuit, supply, f, ca, scale):
    g = math.ldexp(1.0, scale)
    vm = []
    for fk in f:
        try:
            vm.append(complex(forward(ca, circuit, supply, fk, 12.0).vm) * g)
        except SelfsenseError:
            vm.append(6.0 * g + 0j)
    try:
        # known limitation, left alone (selfsense/identify.py): transducer_impedance forms
        # Zt = Rs - j/(w Ca) in numpy, which overflows (a warning, then inf) where Ca is
        # representable but its reactance is not; the fit then reports NOT_FINITE
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            r = identify(np.full(len(f), 12.0 * g + 0j), np.array(vm), circuit, supply, f)
    except SelfsenseError as e:
        assert named(e, CONFIG | {"tones"}), str(e)
        return
    ok = r.status == 0
    assert np.all(
        np.isfinite(r.rs[ok]) & np.isfinite(r.g[ok]) & (r.ca[ok] > 0) & np.isfinite(r.ca[ok])
    )
    assert np.isnan(r.ca[~ok]).all() and np.isnan(r.rs[~ok]).all()


@given(
    gain=wide(1e-3, 1e4),
    att=wide(1e-3, 10.0),
    cutoff=st.one_of(st.just(math.inf), wide(1.0, 1e8)),
    q=wide(1e-2, 1e2),
    f=freqs,
    re_=signed(wide(1e-3, 1e4)),
    im_=signed(wide(1e-3, 1e4)),
)
def test_chain_response_and_deembedding_are_never_nan(gain, att, cutoff, q, f, re_, im_):
    try:
        chain = Chain(
            gain=gain, attenuation=att, cutoff=cutoff, q=q, offset=1.25, adc=Adc(12, 0.0, 2.5)
        )
    except SelfsenseError as e:
        assert named(e, {"gain", "attenuation"}), str(e)
        return
    h = chain.response(f)
    assert not (math.isnan(h.real) or math.isnan(h.imag)), f"{chain} response({f}) = {h}"
    codes = complex(re_, im_)
    try:
        z = chain.deembed(codes, f)
    except SelfsenseError as e:
        # a finite phasor whose chain input is beyond the float range: named
        assert "phasor_codes: element 0 is finite but its result overflows" in str(e), str(e)
        return
    assert math.isfinite(z.real) and math.isfinite(z.imag), f"{chain}.deembed({codes}, {f}) = {z}"
    if h != 0 and math.isfinite(abs(h)) and 1e-250 < abs(h) < 1e250 and abs(codes) < 1e250:
        want = codes * (2.5 / 4096) / h  # lsb of the 12-bit 0-2.5 V ADC
        assert abs(z - want) <= 1e-12 * abs(want) + 1e-320, (
            z,
            want,
        )  # subnormals keep fewer digits


coefficient = signed(_EXP.map(lambda e: 10.0**e))


@st.composite
def maps(draw):
    kind = draw(st.sampled_from(["polynomial", "exponential", "monotone"]))
    if kind == "polynomial":
        params = {
            "coeffs": draw(st.lists(coefficient, min_size=1, max_size=9)),
            "centre": draw(coefficient),
            "scale": draw(_EXP.map(lambda e: 10.0**e)),
        }
    elif kind == "exponential":
        params = {
            "a": draw(coefficient),
            "b": draw(coefficient),
            "c": draw(coefficient),
            "centre": draw(coefficient),
            "scale": draw(_EXP.map(lambda e: 10.0**e)),
        }
    else:
        x = sorted(set(draw(st.lists(coefficient, min_size=2, max_size=8))))
        y = draw(st.lists(coefficient, min_size=len(x), max_size=len(x)))
        params = {"x": x, "y": y}
    return kind, params


@given(m=maps(), xs=st.lists(signed(_EXP.map(lambda e: 10.0**e)), min_size=1, max_size=8))
def test_calibration_values_are_finite_or_named(m, xs):
    kind, params = m
    try:
        cal = Calibration(kind, params)
    except SelfsenseError as e:
        assert named(e, {"coeffs", "a", "b", "c", "centre", "scale", "x", "y", "slopes"}), str(e)
        return
    x = np.array(xs)
    try:
        y = cal(x)
    except SelfsenseError as e:
        i = int(re.search(r"x: element (\d+) is finite but its result overflows", str(e)).group(1))
        # the named element overflows on its own too, and every earlier one is finite
        with pytest.raises(SelfsenseError, match="x: element 0 is finite but its result overflows"):
            cal(float(x[i]))
        assert all(math.isfinite(cal(float(v))) for v in x[:i])
        return
    assert np.all(np.isfinite(y)), f"{kind} {params}: {x} -> {y}"
    assert all(cal(float(v)) == yv for v, yv in zip(x, y, strict=True))


@given(circuit=circuits, supply=supplies, m=st.sampled_from(METHODS[:4]))
def test_pipeline_refuses_or_keeps_its_record_contract(circuit, supply, m):
    method, estimate = m
    f, fs = 1e3, 40e3
    try:
        p = build_pipeline(
            f, fs, 400, circuit=circuit, supply=supply, method=method, estimate=estimate
        )
    except SelfsenseError as e:
        assert named(e, CONFIG), str(e)
        return
    try:
        vm = complex(forward(300e-12, circuit, supply, f, 12.0).vm)
    except SelfsenseError:
        vm = 6.0 + 0j
    e = np.exp(2j * np.pi * f * np.arange(1200) / fs)
    r = records(p.process(np.stack([12 * e.real, (vm * e).real], axis=1)))
    bad = r["solve_status"] != 0
    assert np.isnan(r["ca"][bad]).all(), "failed windows must carry NaN"
    assert np.all(np.isfinite(r["ca"][~bad]) & (r["ca"][~bad] > 0)), r["ca"]


# ----------------------------------------------------------------- regression cases


def test_regression_forward_of_absurd_networks_was_nan():
    # each gave NaN phasors without an error before (Rps 1e200, Rpp 1e-300, Cf 1e-300,
    # Ct 1e300, f 1e-300, Rm 1e200, Ca 1e-300)
    seed = dict(rm=31.1e3, ct=220e-12, rs=1.0, rps=70.7, rpp=6.4e9, cf=3e-9, f=1e3, ca=470e-12)
    for k, v in [
        ("rps", 1e200),
        ("rpp", 1e-300),
        ("cf", 1e-300),
        ("ct", 1e300),
        ("f", 1e-300),
        ("rm", 1e200),
        ("ca", 1e-300),
    ]:
        d = seed | {k: v}
        r = forward(
            [d["ca"]],
            Circuit(d["rm"], d["ct"], d["rs"]),
            Supply(d["rps"], d["rpp"], d["cf"]),
            d["f"],
            12.0,
        )
        assert all(
            np.isfinite(getattr(r, n)).all() for n in ("vm", "vj", "im", "it", "ia", "va", "vo")
        ), (k, r)
        np.testing.assert_allclose(r.vm + r.vj, 12.0, rtol=1e-14)


def test_regression_hopeless_solver_constants_are_named():
    c, s = Circuit.authors_board(), Supply.authors_firmware()
    cases = [
        (
            Circuit(1e-310, 220e-12, 1.0),
            s,
            1e3,
            r"rm = 1e-310 is out of range: requires 1/f64::MAX <= rm",
        ),
        (
            Circuit(31.1e3, 1e300, 1.0),
            s,
            1e10,
            r"ct = 1e300 is out of range: requires 0 < ct <= f64::MAX / \(2\*pi\*f\)",
        ),
        (c, Supply(70.7, math.inf, 1e-300), 1e-10, r"cf = 1e-300 is out of range"),
        (c, s, 1e308, r"f = 1e308 is out of range: requires 0 < f <= f64::MAX / \(2\*pi\)"),
    ]
    for circuit, supply, f, msg in cases:
        with pytest.raises(SelfsenseError, match=msg):
            solve_capacitance(
                np.array([12.0 + 0j]), np.array([6.0 + 1j]), circuit, supply, f, full=True
            )


def test_regression_huge_measurements_solve_like_ordinary_ones():
    c, s = Circuit.authors_board(), Supply.authors_firmware()
    vm = complex(forward(470e-12, c, s, 1e3, 12.0).vm)
    for g in (1e-300, 1e-160, 1e160, 1e295):  # gave ZERO_CURRENT / NOT_CAPACITIVE before
        for method in ("phasor", "a1_exact"):
            got = solve_capacitance(
                np.array([12.0 * g + 0j]), np.array([vm * g]), c, s, 1e3, method=method
            )
            assert abs(got[0] / 470e-12 - 1) < 1e-9, (g, method, got)


def test_regression_calibration_overflow_is_named_not_inf():
    cal = Calibration("polynomial", {"coeffs": [0.0, 1e300], "centre": 0.0, "scale": 1.0})
    assert cal(1.0) == 1e300
    with pytest.raises(SelfsenseError, match="x: element 1 is finite but its result overflows"):
        cal(np.array([1.0, 1e10]))
    with pytest.raises(SelfsenseError, match="x: element 0 is finite but its result overflows"):
        CalibrationMap.exponential(0.0, 1.0, 1e300)(1.0)


def test_regression_deembedding_through_an_underflowed_response():
    chain = Chain.seed_board()
    assert chain.response(1e200) == 0
    z = chain.deembed(1e-300 + 0j, 1e200)
    want = (
        -(1e-300 * (2.5 / 4096)) * 1e196 * 1e196 / (1.0 * 0.1)
    )  # codes·lsb·(1 − (f/fc)²)/(gain·att)
    assert abs(z - want) <= 1e-12 * abs(want), z
    with pytest.raises(
        SelfsenseError, match="phasor_codes: element 0 is finite but its result overflows"
    ):
        chain.deembed(1.0 + 0j, 1e200)


def test_regression_solve_condition_of_absurd_networks_was_nan():
    c, s = Circuit.authors_board(), Supply.authors_firmware()
    # Ct = 1e300 F and f = 1e-300 Hz gave inf/inf = NaN
    assert solve_condition([470e-12], Circuit(31.1e3, 1e300, 1.0), s, 1e3)[0] == math.inf
    assert solve_condition([470e-12], c, s, 1e-300)[0] >= 1
    # ordinary networks: the docstring's product, term by term
    ca = np.array([96e-12, 470e-12, 1259e-12])
    r = forward(ca, c, s, 1e3, 1.0)
    zt = r.va / r.ia
    want = (
        (1 / abs(r.vj))
        * (abs(r.im) / abs(r.ia))
        * (abs(r.vj) / abs(r.va))
        * (abs(zt) / abs(zt.imag))
    )
    np.testing.assert_allclose(solve_condition(ca, c, s, 1e3), want, rtol=1e-12)
