"""Controllers: core against the pure-Python reference, and each feature on its own."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from selfsense import Biquad, LowPass1, Pid, PidFlags, SelfsenseError
from selfsense.reference.control import ReferenceBiquad, ReferenceLowPass1, ReferencePid

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
gain = st.floats(-10, 10, allow_nan=False)
maybe_nan = st.one_of(finite, finite, finite, st.just(math.nan), st.just(math.inf))


@st.composite
def pid_kwargs(draw):
    lo = draw(st.floats(-50, 0))
    hi = lo + draw(st.floats(0.1, 100))
    ilo = draw(st.floats(-100, 0))
    kw = dict(
        kp=draw(gain),
        ki=draw(gain),
        kd=draw(st.floats(0, 1)),
        dt=draw(st.floats(1e-4, 0.1)),
        tf=draw(st.floats(0, 0.05)),
        b=draw(st.floats(0, 1)),
        c=draw(st.floats(0, 1)),
        out_min=lo,
        out_max=hi,
        int_min=ilo,
        int_max=ilo + draw(st.floats(0, 200)),
        slew=draw(st.sampled_from([math.inf, 1.0, 100.0])),
        anti_windup=draw(st.sampled_from(["conditional", "back_calculation", "none"])),
        tt=draw(st.floats(1e-3, 1.0)),
    )
    return kw


@given(
    pid_kwargs(),
    st.lists(
        st.tuples(maybe_nan, maybe_nan, finite, st.one_of(st.none(), st.floats(1e-4, 0.1))),
        min_size=1,
        max_size=60,
    ),
    st.lists(st.tuples(st.integers(0, 59), st.one_of(st.none(), finite)), max_size=3),
)
def test_pid_core_equals_reference_bit_for_bit(kw, steps, mode_changes):
    core, ref = Pid(**kw), ReferencePid(**kw)
    switches = dict(mode_changes)
    for k, (r, y, ff, dt) in enumerate(steps):
        if k in switches:
            u = switches[k]
            for c in (core, ref):
                c.set_auto() if u is None else c.set_manual(u)
        u = core.step(r, y, ff, dt)
        o = ref.step(r, y, ff, dt)
        assert core.terms == (o.u, o.p, o.i, o.d, o.ff, o.flags)
        assert u == o.u


@given(
    st.floats(0.1, 100),
    st.floats(1e-4, 0.05),
    st.lists(st.one_of(finite, st.just(math.nan)), min_size=1, max_size=80),
)
def test_lowpass1_core_equals_reference(fc, dt, xs):
    core, ref = LowPass1(fc, dt), ReferenceLowPass1(fc, dt)
    for x in xs:
        assert core.step(x) == ref.step(x)
    blk = LowPass1(fc, dt).process(np.array(xs))
    ref2 = ReferenceLowPass1(fc, dt)
    assert blk.tolist() == [ref2.step(x) for x in xs]


@given(
    st.sampled_from(["lowpass", "highpass", "bandpass", "notch"]),
    st.floats(10, 15_000),
    st.floats(0.3, 10),
    st.lists(finite, min_size=1, max_size=80),
)
def test_biquad_core_equals_reference(kind, f0, q, xs):
    bq = getattr(Biquad, kind)(f0, q, 40_000.0)
    b, a = bq.coefficients
    ref = ReferenceBiquad(b, a)
    assert bq.process(np.array(xs)).tolist() == [ref.step(x) for x in xs]


def test_paper_gains_step_response_has_no_derivative_kick():
    pid = Pid(0.045, 0.9, 0.001, 1 / 90, tf=0.01)
    pid.step(4.0, 4.0)
    pid.step(16.0, 4.0)
    u, p, i, d, ff, flags = pid.terms
    assert d == 0.0
    assert p == pytest.approx(0.045 * 12, rel=1e-15)
    assert i == pytest.approx(0.9 / 90 * 12, rel=1e-15)


def test_conditional_integration_unwinds_immediately():
    pid = Pid(0.1, 5.0, 0.0, 0.01, out_min=0.0, out_max=1.0)
    pid.run(20.0, np.zeros(2000))
    assert pid.flags & PidFlags.SATURATED
    assert pid.integral <= 1.0
    out = pid.run(0.0, np.full(10, 5.0))
    assert out["u"][0] < 1.0  # leaves the limit on the first reversed step


def test_block_mode_equals_streaming_and_continues_state():
    rng = np.random.default_rng(3)
    y = rng.normal(size=500)
    r = np.where(np.arange(500) < 250, 4.0, 16.0)
    kw = dict(tf=0.01, out_min=-2, out_max=2, slew=50.0)
    a = Pid(0.045, 0.9, 0.001, 1 / 90, **kw)
    us = [a.step(rk, yk) for rk, yk in zip(r, y, strict=True)]
    b = Pid(0.045, 0.9, 0.001, 1 / 90, **kw)
    out = b.run(r[:100], y[:100])
    out2 = b.run(r[100:], y[100:])
    assert np.concatenate([out["u"], out2["u"]]).tolist() == us
    assert out["flags"].dtype == np.uint8


def test_nan_measurement_holds_output_and_flags():
    pid = Pid(1.0, 1.0, 0.0, 0.1)
    u1 = pid.step(1.0, 0.0)
    i1 = pid.integral
    assert pid.step(1.0, math.nan) == u1
    assert pid.flags == PidFlags.NAN_HOLD
    assert pid.integral == i1


def test_bumpless_transfer():
    pid = Pid(0.045, 0.9, 0.001, 1 / 90, out_min=0, out_max=2)
    pid.set_manual(1.3)
    for _ in range(5):
        assert pid.step(10.0, 9.0) == 1.3
    assert pid.manual
    pid.set_auto()
    assert pid.step(10.0, 9.0) == pytest.approx(1.3 + 0.9 / 90, abs=1e-12)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(dt=0.0), "dt"),
        (dict(kp=math.nan), "kp"),
        (dict(tf=-1.0), "tf"),
        (dict(out_min=1.0, out_max=0.0), "out_max"),
        (dict(int_min=1.0, int_max=0.0), "int_max"),
        (dict(slew=0.0), "slew"),
        (dict(tt=-1.0), "tt"),
        (dict(anti_windup="sometimes"), "anti_windup"),
    ],
)
def test_pid_rejects_bad_parameters_by_name(kwargs, name):
    base = dict(kp=1.0, ki=1.0, kd=0.0, dt=0.01)
    base.update(kwargs)
    with pytest.raises(ValueError, match=name):
        Pid(**base)


def test_filters_reject_bad_parameters_by_name():
    with pytest.raises(SelfsenseError, match="cutoff"):
        LowPass1(0.0, 0.01)
    with pytest.raises(SelfsenseError, match="dt"):
        LowPass1(5.0, math.inf)
    with pytest.raises(SelfsenseError, match="f0"):
        Biquad.lowpass(30e3, 0.7, 40e3)
    with pytest.raises(SelfsenseError, match="poles"):
        Biquad([1, 0, 0], [0, 1.5])


def test_run_checks_lengths():
    pid = Pid(1.0, 0.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="setpoint has 3 values but measurement has 4"):
        pid.run(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="measurement must be a 1-D array"):
        pid.run(1.0, 2.0)


@settings(max_examples=20)
@given(st.floats(0.5, 50), st.floats(1e-3, 0.02))
def test_lowpass1_gain_at_corner_matches_its_discrete_response(fc, dt):
    """Measured gain at the corner of the step-invariant discretisation vs its exact response
    (at >= 20 samples per cycle, so the sampled peak is within 1.3 % of the true one)."""
    fc = min(fc, 0.05 / dt)
    lp = LowPass1(fc, dt)
    lp.value = 0.0
    n = int(20 / (fc * dt)) + 200
    t = np.arange(n) * dt
    y = lp.process(np.sin(2 * np.pi * fc * t))
    tail = y[n // 2 :]
    a = -math.expm1(-2 * math.pi * fc * dt)
    z = np.exp(1j * 2 * np.pi * fc * dt)
    want = abs(a / (1 - (1 - a) / z))
    assert np.max(np.abs(tail)) == pytest.approx(want, rel=0.02)


def test_block_mode_without_terms_gives_the_same_commands():
    y = np.random.default_rng(5).normal(0.5, 0.1, 3000)
    a = Pid(0.045, 0.9, 0.001, 1 / 90, out_min=0, out_max=1.2).run(0.6, y)
    b = Pid(0.045, 0.9, 0.001, 1 / 90, out_min=0, out_max=1.2).run(0.6, y, terms=False)
    assert set(b) == {"u", "flags"}
    assert b["u"].tolist() == a["u"].tolist() and b["flags"].tolist() == a["flags"].tolist()


def test_block_mode_into_a_reused_buffer():
    y = np.random.default_rng(6).normal(0.5, 0.1, 2000)
    ref = Pid(0.045, 0.9, 0.001, 1 / 90, out_min=0, out_max=1.2).run(0.6, y)
    buf = np.full(2000, np.nan)
    got = Pid(0.045, 0.9, 0.001, 1 / 90, out_min=0, out_max=1.2).run(0.6, y, terms=False, out=buf)
    assert got["u"] is buf and buf.tolist() == ref["u"].tolist()
    assert got["flags_any"] == int(np.bitwise_or.reduce(ref["flags"]))
    with pytest.raises(ValueError, match="out has 3 values"):
        Pid(1, 1, 0, 0.1).run(0.0, y, terms=False, out=np.zeros(3))
    with pytest.raises(ValueError, match="terms=False"):
        Pid(1, 1, 0, 0.1).run(0.0, y, out=buf)


def test_pid_flags_are_the_cores_bits():
    import ast
    import inspect

    from selfsense import _core
    from selfsense.control import controllers
    from selfsense.reference import control as reference

    assert [(f.name, f.value) for f in PidFlags] == list(_core.PID_FLAGS)
    names = [n for n, _ in _core.PID_FLAGS]
    # the names type checkers see and the docstring documents are the core's
    tree = ast.parse(inspect.getsource(controllers))
    body = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "PidFlags").body
    block = next(n for n in body if isinstance(n, ast.If))  # ``if TYPE_CHECKING:``
    assert [n.target.id for n in block.body if isinstance(n, ast.AnnAssign)] == names
    doc = PidFlags.__doc__ or ""
    assert [
        ln.strip() for ln in doc.splitlines() if ln.startswith("    ") and ln.strip().isupper()
    ] == names
    # the pure-Python twin keeps its own copy of the bits: it must be the core's
    assert {n: getattr(reference, n) for n in names} == dict(_core.PID_FLAGS)
    pid = Pid(1.0, 0.0, 0.0, 0.1)
    pid.set_manual(0.5)
    pid.step(0.0, 0.0)
    assert pid.flags == PidFlags.MANUAL
