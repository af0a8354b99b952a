"""Non-physical measurements: NaN plus a status per element in array mode, a ValueError
naming the parameter in scalar mode; argument errors name the argument."""

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from selfsense import (
    METHODS,
    Circuit,
    SelfsenseError,
    SolveStatus,
    Supply,
    forward,
    solve_capacitance,
)
from selfsense.reference import solve as ref

EXAMPLES = int(os.environ.get("SELFSENSE_EXAMPLES", "300"))

C, S, F = Circuit.authors_board(), Supply.authors_firmware(), 1e3
VNET = 12.0
VM_OK = complex(forward(470e-12, C, S, F, VNET).vm)

BAD = [
    (math.nan, VM_OK, SolveStatus.NOT_FINITE, "vnet"),
    (VNET, complex(math.inf, 0), SolveStatus.NOT_FINITE, "vm"),
    (0.0, VM_OK, SolveStatus.NO_SIGNAL, "vnet"),
    (VNET, VNET, SolveStatus.VM_NOT_BELOW_VNET, "vm"),
    (VNET, 13j, SolveStatus.VM_NOT_BELOW_VNET, "vm"),
    (VNET, 0.0, SolveStatus.ZERO_CURRENT, "vm"),
    (VNET, VM_OK.conjugate(), SolveStatus.NOT_CAPACITIVE, "vm"),  # an inductive reading
]


def test_status_names_match_the_reference_codes():
    for s in SolveStatus:
        assert getattr(ref, s.name) == int(s)
    assert [s.name for s in SolveStatus][:4] == [
        "OK",
        "NOT_FINITE",
        "NO_SIGNAL",
        "VM_NOT_BELOW_VNET",
    ]


@pytest.mark.parametrize("method", ["phasor", "a1_exact"])
def test_array_mode_flags_each_bad_element_and_solves_the_rest(method):
    vnet = np.array([VNET] + [b[0] for b in BAD] + [VNET], dtype=complex)
    vm = np.array([VM_OK] + [b[1] for b in BAD] + [VM_OK])
    sol = solve_capacitance(vnet, vm, C, S, F, method=method, full=True)
    assert list(sol.status) == [0] + [int(b[2]) for b in BAD] + [0]
    assert sol.ca[0] == pytest.approx(470e-12, rel=1e-12) and sol.ca[-1] == pytest.approx(
        470e-12, rel=1e-12
    )
    for arr in (sol.ca, sol.rs, sol.rp, sol.tan_delta):
        assert np.all(np.isnan(arr[1:-1]))
    ca = solve_capacitance(vnet, vm, C, S, F, method=method)
    assert np.array_equal(np.isnan(ca), sol.status != 0)


@pytest.mark.parametrize("method", ["a1", "a1_printed"])
def test_a1_chains_never_raise_in_array_mode(method):
    vm = np.array([b[1] for b in BAD])
    vnet = np.array([b[0] for b in BAD], dtype=complex)
    sol = solve_capacitance(vnet, vm, C, S, F, method=method, full=True)
    assert np.all(sol.status != 0) and np.all(np.isnan(sol.ca))
    # The screening statuses are shared by every method.
    assert list(sol.status[:6]) == [int(b[2]) for b in BAD[:6]]


@pytest.mark.parametrize("vnet,vm,status,name", BAD)
def test_scalar_mode_raises_naming_the_parameter(vnet, vm, status, name):
    with pytest.raises(SelfsenseError, match=rf"^{name}"):
        solve_capacitance(vnet, vm, C, S, F)


def test_scalar_mode_messages_say_why():
    with pytest.raises(ValueError, match=r"^vm: non-physical measurement: \|vm\| >= \|vnet\|"):
        solve_capacitance(VNET, 12.5, C, S, F)
    with pytest.raises(ValueError, match="^vnet must be finite"):
        solve_capacitance(math.nan, VM_OK, C, S, F)
    c, s = Circuit(31.1e3, 220e-12, 10e3), Supply(70.7, 6.4e9, 1e-6)
    vm = complex(forward(100e-9, c, s, F, VNET).vm)
    with pytest.raises(ValueError, match="^vm: .*arcsine"):
        solve_capacitance(VNET, vm, c, s, F, method="a1_printed")  # A1-3 with cos(theta)
    with pytest.raises(ValueError, match="^vm: .*not capacitive"):
        solve_capacitance(VNET, VM_OK, C, S, F, method="a1_printed")


def test_scalar_full_returns_floats():
    sol = solve_capacitance(VNET, VM_OK, C, S, F, full=True)
    assert isinstance(sol.ca, float) and sol.ca == pytest.approx(470e-12, rel=1e-12)
    assert sol.rs == pytest.approx(1.0, abs=1e-3) and sol.rp == math.inf and sol.status == 0


def test_argument_errors_name_the_argument():
    with pytest.raises(
        ValueError, match="^method must be 'phasor', 'a1_exact', 'a1' or 'a1_printed', got \"A2\""
    ):
        solve_capacitance(VNET, VM_OK, C, S, F, method="A2")
    with pytest.raises(ValueError, match="^estimate must be 'rs' or 'rp'"):
        solve_capacitance(VNET, VM_OK, C, S, F, estimate="ca")
    with pytest.raises(ValueError, match="^estimate='rp' needs method='phasor'"):
        solve_capacitance(VNET, [VM_OK], C, S, F, method="a1", estimate="rp")
    with pytest.raises(SelfsenseError, match="^f = -1 is out of range"):
        solve_capacitance(VNET, [VM_OK], C, S, -1.0)
    with pytest.raises(ValueError, match="shape mismatch"):
        solve_capacitance(np.ones(2), np.ones(3), C, S, F)


def test_broadcasting_and_shapes():
    vm = forward(np.array([[100e-12, 200e-12, 300e-12], [1e-9, 2e-9, 3e-9]]), C, S, F, VNET).vm
    ca = solve_capacitance(VNET, vm, C, S, F)
    assert ca.shape == (2, 3)
    np.testing.assert_allclose(ca, [[100e-12, 200e-12, 300e-12], [1e-9, 2e-9, 3e-9]], rtol=1e-12)
    # vnet per row, broadcast along the columns.
    ca2 = solve_capacitance(np.full((2, 1), VNET), vm, C, S, F)
    np.testing.assert_array_equal(ca, ca2)
    # vm scalar, vnet array: one reading for several drive phasors.
    vm1 = complex(forward(470e-12, C, S, F, 1.0).vm)
    out = solve_capacitance(np.array([1.0, 2.0, 3.0]), vm1 * np.array([1.0, 2.0, 3.0])[0], C, S, F)
    assert out.shape == (3,) and out[0] == pytest.approx(470e-12, rel=1e-12)
    assert solve_capacitance(VNET, np.zeros(0, complex), C, S, F).shape == (0,)
    # Non-contiguous and non-complex inputs are accepted.
    vm_nc = np.repeat(vm.ravel(), 2)[::2]
    np.testing.assert_allclose(solve_capacitance(VNET, vm_nc, C, S, F), ca.ravel(), rtol=1e-12)


finite = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=max(300, EXAMPLES), deadline=None)
@given(
    st.lists(st.tuples(finite, finite, finite, finite), min_size=1, max_size=8),
    st.sampled_from(METHODS),
)
def test_arbitrary_input_never_raises_and_matches_the_reference_status(rows, method):
    vnet = np.array([complex(a, b) for a, b, _, _ in rows])
    vm = np.array([complex(c, d) for _, _, c, d in rows])
    with np.errstate(all="ignore"):
        sol = solve_capacitance(vnet, vm, C, S, F, method=method, full=True)
    ok = sol.status == 0
    assert np.all(np.isfinite(sol.ca[ok]) & (sol.ca[ok] > 0)) and np.all(np.isnan(sol.ca[~ok]))
    # The screening statuses (NOT_FINITE, NO_SIGNAL, VM_NOT_BELOW_VNET) agree with the
    # reference wherever the plain-float reference itself is safe from over/underflow
    # (components 0 or within 1e-150 ... 1e150) and |vm| is not |vnet| to within rounding.
    for i, (a, b) in enumerate(zip(vnet, vm, strict=True)):
        parts = (a.real, a.imag, b.real, b.imag)
        if not all(
            math.isnan(x) or math.isinf(x) or x == 0 or 1e-150 <= abs(x) <= 1e150 for x in parts
        ):
            continue
        if np.isfinite(a) and np.isfinite(b) and a != 0 and abs(abs(b) / abs(a) - 1) < 1e-12:
            continue
        want = ref.solve([a], [b], C.rm, C.ct, C.rs, S.rps, S.rpp, S.cf, F, method=method)[0]
        if want.status in (1, 2, 3) or sol.status[i] in (1, 2, 3):
            assert sol.status[i] == want.status


def test_binding_checks_lengths_itself():
    from selfsense import _core

    args = (C, S, F, "phasor", "rs", False)
    with pytest.raises(
        SelfsenseError,
        match=r"^vm has the wrong number of elements \(1 or the output length\): expected 2, got 3",
    ):
        _core.solve_array(np.ones(2, complex), np.ones(3, complex), *args)
    with pytest.raises(ValueError, match="^vm: .*contiguous"):
        _core.solve_array(np.ones(1, complex), np.ones(6, complex)[::2], *args)
