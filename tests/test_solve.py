"""Forward model and solvers: core == pure-Python reference, and forward -> inverse round trips.

Valid domain of the round trips: the exact solves lose digits only to the cancellations
``solve_condition`` measures (relative error ~ kappa * 2.2e-16). ``kappa <= 1e5`` is
where 1e-9 is reachable; outside it we check the error against the bound instead.
"""

import cmath
import math
import os

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from selfsense import Circuit, Supply, forward, solve_capacitance, solve_condition
from selfsense.reference import solve as ref

EXAMPLES = int(os.environ.get("SELFSENSE_EXAMPLES", "200"))
EPS = 2.220446049250313e-16
VALID_KAPPA = 1e5


def log_uniform(lo, hi):
    return st.floats(math.log(lo), math.log(hi)).map(math.exp)


# The parameter ranges: Rm 1 kOhm-10 MOhm, Ca 10 pF-100 nF, Cf 100 pF-1 uF, Rpp 1 MOhm-100 GOhm,
# Rs 0-100 kOhm, f 100 Hz-100 kHz; plus Ct 22 pF-2.2 nF, Rps 0-10 kOhm.
points = st.fixed_dictionaries(
    {
        "rm": log_uniform(1e3, 1e7),
        "ct": log_uniform(22e-12, 2.2e-9),
        "rs": st.one_of(st.just(0.0), st.floats(0.0, 1e5)),
        "rps": st.one_of(st.just(0.0), st.floats(0.0, 1e4)),
        "rpp": st.one_of(log_uniform(1e6, 1e11), st.just(math.inf)),
        "cf": log_uniform(100e-12, 1e-6),
        "f": log_uniform(100.0, 1e5),
        "ca": log_uniform(10e-12, 100e-9),
    }
)


def setup(p, rp=None):
    return Circuit(p["rm"], p["ct"], p["rs"], rp), Supply(p["rps"], p["rpp"], p["cf"])


def ref_args(p):
    return (p["rm"], p["ct"], p["rs"], p["rps"], p["rpp"], p["cf"], p["f"])


# --- forward model ---------------------------------------------------------------------


@settings(max_examples=EXAMPLES, deadline=None)
@given(points, st.one_of(st.none(), log_uniform(1e3, 1e12)))
def test_forward_matches_reference_and_kirchhoff(p, rp):
    c, s = setup(p, rp)
    vnet = 12.0 * cmath.exp(0.3j)
    cas = [p["ca"], 2.5 * p["ca"]]
    got = forward(cas, c, s, p["f"], vnet)
    want = ref.forward(cas, c.rm, c.ct, c.rs, c.rp_or_inf, s.rps, s.rpp, s.cf, p["f"], vnet)
    for i, w in enumerate(want):
        for name in w._fields:
            a, b = complex(getattr(got, name)[i]), getattr(w, name)
            assert abs(a - b) <= 1e-12 * abs(b) + 1e-300, name
    # Kirchhoff: Vnet = Vm + Vj, Im = It + Ia, Vj = Va + Vo (relative to the largest term).
    assert np.all(np.abs(got.vm + got.vj - vnet) <= 1e-13 * 12.0)
    assert np.all(
        np.abs(got.im - got.it - got.ia) <= 1e-13 * np.maximum(np.abs(got.im), np.abs(got.it))
    )
    assert np.all(
        np.abs(got.va + got.vo - got.vj) <= 1e-13 * np.maximum(np.abs(got.va), np.abs(got.vo))
    )


def test_forward_keeps_the_shape_and_rejects_bad_ca():
    c, s = Circuit.authors_board(), Supply.authors_firmware()
    r = forward(np.full((2, 3), 300e-12), c, s, 1e3, 12.0)
    assert r.vm.shape == (2, 3) and r.vm.dtype == np.complex128
    with pytest.raises(ValueError, match=r"^ca = -1e-9 is out of range: requires 0 < ca < inf"):
        forward([1e-9, -1e-9], c, s, 1e3, 12.0)
    with pytest.raises(ValueError, match="^ca must be finite: element 1"):
        forward([1e-9, math.nan], c, s, 1e3, 12.0)
    with pytest.raises(ValueError, match="^f = 0 is out of range"):
        forward([1e-9], c, s, 0.0, 12.0)


# --- core == reference, every method, physical and perturbed measurements ---------------


@settings(max_examples=EXAMPLES, deadline=None)
@given(
    points,
    st.sampled_from(["phasor", "phasor_rp", "a1_exact", "a1", "a1_printed"]),
    st.floats(-0.2, 0.2),
    st.floats(-0.2, 0.2),
)
def test_core_matches_reference(p, method, dmag, dphase):
    c, s = setup(p)
    vnet = 1.0
    vm_true = complex(forward(p["ca"], c, s, p["f"], vnet).vm)
    # The exact reading and a perturbed one (which may be non-physical).
    vms = [vm_true, vm_true * (1.0 + dmag) * cmath.exp(1j * dphase)]
    m, est = ("phasor", "rp") if method == "phasor_rp" else (method, "rs")
    got = solve_capacitance(vnet, np.array(vms), c, s, p["f"], method=m, full=True, estimate=est)
    want = ref.solve([vnet] * 2, vms, *ref_args(p), method=m, estimate=est)
    kappa = float(solve_condition(p["ca"], c, s, p["f"]))
    tol = (1e-12 if m in ("phasor", "a1_exact") else 1e-10) * max(kappa, 1.0)
    for i, w in enumerate(want):
        assert got.status[i] == w.status
        if w.status != 0:
            assert all(
                math.isnan(float(getattr(got, n)[i])) for n in ("ca", "rs", "rp", "tan_delta")
            )
            continue
        wc = 2 * math.pi * p["f"] * w.ca  # the dielectric's susceptance, S
        assert abs(got.ca[i] - w.ca) <= tol * w.ca
        # Rs on the scale of |Zt|; Rp as a conductance on the scale of w*Ca; tan delta absolute.
        assert abs(got.rs[i] - w.rs) <= tol * (abs(w.rs) + 1.0 / wc)
        assert abs(1.0 / got.rp[i] - 1.0 / w.rp) <= tol * (abs(1.0 / w.rp) + wc)
        assert abs(got.tan_delta[i] - w.tan_delta) <= tol * (1.0 + abs(w.tan_delta))


# --- round trips -------------------------------------------------------------------------


@settings(max_examples=EXAMPLES, deadline=None)
@given(points, st.sampled_from(["phasor", "a1_exact"]))
def test_exact_methods_round_trip(p, method):
    c, s = setup(p)
    vm = forward(p["ca"], c, s, p["f"], 1.0).vm
    kappa = float(solve_condition(p["ca"], c, s, p["f"]))
    sol = solve_capacitance(1.0, np.atleast_1d(vm), c, s, p["f"], method=method, full=True)
    err = abs(sol.ca[0] - p["ca"]) / p["ca"]
    # Everywhere: the error is what the conditioning predicts (measured factor <= 4).
    assert err <= 20.0 * kappa * EPS
    if kappa <= VALID_KAPPA:
        assert sol.status[0] == 0
        assert err <= 1e-9
        xca = 1.0 / (2 * math.pi * p["f"] * p["ca"])
        assert abs(sol.rs[0] - p["rs"]) <= 1e-9 * (p["rs"] + xca) * max(1.0, kappa)


def test_the_valid_domain_is_most_of_the_range():
    # Not a vacuous domain: over a log-uniform draw of the ranges, kappa <= 1e5 for > 90 %.
    rng = np.random.default_rng(7)
    n = 400
    lu = lambda lo, hi: np.exp(rng.uniform(np.log(lo), np.log(hi), n))  # noqa: E731
    rm, ct, cf, rpp, f, ca = (
        lu(1e3, 1e7),
        lu(22e-12, 2.2e-9),
        lu(1e-10, 1e-6),
        lu(1e6, 1e11),
        lu(100, 1e5),
        lu(1e-11, 1e-7),
    )
    rs, rps = rng.uniform(0, 1e5, n), rng.uniform(0, 1e4, n)
    k = [
        float(
            solve_condition(
                ca[i], Circuit(rm[i], ct[i], rs[i]), Supply(rps[i], rpp[i], cf[i]), f[i]
            )
        )
        for i in range(n)
    ]
    assert np.mean(np.array(k) <= VALID_KAPPA) > 0.9


@settings(max_examples=EXAMPLES, deadline=None)
@given(points, log_uniform(1e3, 1e12))
def test_phasor_recovers_rp_and_tan_delta(p, rp):
    c, s = setup(p, rp)
    vm = forward(p["ca"], c, s, p["f"], 1.0).vm
    w = 2 * math.pi * p["f"]
    # Conditioning of (Ca, Rp) from 1/(Zt - Rs): kappa of the lossless solve times the
    # weight of Rs in Zt, and for Rp the ratio of the susceptance to the conductance.
    kappa = float(solve_condition(p["ca"], c, s, p["f"]))
    zd = 1.0 / complex(1.0 / rp, w * p["ca"])
    k_ca = kappa * (abs(zd) + p["rs"]) / abs(zd)
    k_rp = k_ca * max(1.0, w * p["ca"] * rp)
    assume(k_rp <= VALID_KAPPA)
    sol = solve_capacitance(
        1.0, np.atleast_1d(vm), c, s, p["f"], method="phasor", full=True, estimate="rp"
    )
    assert sol.status[0] == 0
    assert abs(sol.ca[0] - p["ca"]) <= 1e-9 * p["ca"]
    assert abs(sol.rp[0] - rp) <= 1e-9 * rp
    tand = 1.0 / (w * p["ca"] * rp)
    assert abs(sol.tan_delta[0] - tand) <= 1e-9 * tand


def a1_predicted(p, c, s):
    """Ca that the corrected chain ("a1") must return, predicted from its two approximations:
    the supply impedance of A1-10/14, and A1-18's '+' root with the circuit's Rs."""
    r = forward(p["ca"], c, s, p["f"], 1.0)
    z_exact = ref.supply_impedance(s.rps, s.rpp, s.cf, p["f"])
    z_a1 = ref.supply_impedance_a1(s.rps, s.rpp, s.cf, p["f"])
    zt = complex(r.va / r.ia) - (z_a1 - z_exact)  # what the chain sees as the transducer
    x = -zt.imag
    if not x > 0.0:
        return None  # the chain sees an inductive transducer: no capacitance
    a = abs(zt) ** 2 / x
    if a * a < 4 * c.rs**2:
        return None  # A1-18's radicand is negative
    root = (a + math.sqrt(a * a - 4 * c.rs**2)) / 2
    return 1.0 / (2 * math.pi * p["f"] * root)


@settings(max_examples=EXAMPLES, deadline=None)
@given(points)
def test_a1_error_is_what_its_approximations_predict(p):
    c, s = setup(p)
    kappa = float(solve_condition(p["ca"], c, s, p["f"]))
    assume(kappa <= 1e4)
    vm = forward(p["ca"], c, s, p["f"], 1.0).vm
    sol = solve_capacitance(1.0, np.atleast_1d(vm), c, s, p["f"], method="a1", full=True)
    pred = a1_predicted(p, c, s)
    if pred is None:
        assert sol.status[0] in (5, 6, 7)  # NOT_CAPACITIVE, ASIN_DOMAIN or SQRT_DOMAIN
    elif sol.status[0] == 6:
        # The chain's arcsines sit at +-1 for a (nearly) lossless network, where rounding
        # of the law-of-cosines steps can push them out: allowed only that close to 1.
        assert a1_asin_margin(c, s, p) < 1e-6
    else:
        assert sol.status[0] == 0
        # The asin chain itself loses digits near 90 degrees: 1e-6 covers it.
        assert abs(sol.ca[0] - pred) <= 1e-6 * pred


def a1_asin_margin(c, s, p):
    """min(1 - |sin|) over the arcsine arguments of A1-3, A1-8 and A1-17, from exact phasors."""
    r = forward(p["ca"], c, s, p["f"], 1.0)
    psi = cmath.phase(complex(r.im / r.vj))  # A1-3: Im leads Vj by psi
    chi = cmath.phase(complex(r.im / r.ia))  # A1-8: Im leads Ia by chi
    arg_va = cmath.phase(complex(r.va / r.vj))  # A1-17: the angle of Va against Vj
    return min(1 - abs(math.sin(a)) for a in (psi, chi, arg_va))


def test_a1_is_accurate_where_rpp_dominates_and_wrong_where_comparable():
    c = Circuit(31.1e3, 220e-12, 1.0)
    f, ca = 1e3, 500e-12
    for rpp, lo, hi in [(6.4e9, 0.0, 1e-5), (53e3, 1e-3, 1.0)]:
        s = Supply(70.7, rpp, 3000e-12)
        vm = forward(ca, c, s, f, 12.0).vm
        e = abs(solve_capacitance(12.0, vm, c, s, f, method="a1") / ca - 1)
        assert lo <= e <= hi, (rpp, e)


def test_printed_a1_reproduces_the_notes_example():
    # Design notes section 2: Rm 100 kOhm, Ct 220 pF, Ca 1 nF, Rs 10 kOhm, Cf 10 nF, Rps 1 kOhm,
    # Rpp 1 GOhm, 12 V at 1 kHz: -35 % with both printed forms.
    c, s = Circuit(100e3, 220e-12, 10e3), Supply(1e3, 1e9, 10e-9)
    vm = complex(forward(1e-9, c, s, 1e3, 12.0).vm)
    got = {
        m: solve_capacitance(12.0, vm, c, s, 1e3, method=m)
        for m in ("a1_printed", "a1", "a1_exact", "phasor")
    }
    assert got["a1_printed"] / 1e-9 - 1 == pytest.approx(-0.3507, abs=5e-4)
    assert abs(got["a1"] / 1e-9 - 1) < 1e-5
    assert got["a1_exact"] == pytest.approx(1e-9, rel=1e-12)
    assert got["phasor"] == pytest.approx(1e-9, rel=1e-12)
