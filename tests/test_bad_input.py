"""Bad input for the public Python API.

Every public callable of :mod:`selfsense._core` and the main entry points
(``selfsense.solve``, ``identify``, ``calibration``, ``pipeline``, ``controllers``, ``sim``)
is swept with NaN/inf, signed zeros, subnormals and the float extremes in every scalar
parameter, and with a zoo of arrays: NaN/inf inside, empty, huge-shaped but cheap
(zero-stride broadcast views), non-contiguous and reversed views, read-only arrays, wrong
dtypes (complex, bool, object, str, float16, int8, big-endian), nested lists, and the same
array passed as input and output. The contract, for every call:

* no Rust panic (``pyo3_runtime.PanicException``) and no crash;
* either a clear exception (``SelfsenseError``/``ValueError``/``TypeError``) whose message
  names the parameter at fault, or a result whose NaNs are explained by a status (solve
  and fit status codes, the pipeline's record status, the PID's ``NAN_HOLD`` flag);
* a view in any layout gives what the contiguous float64 copy gives, and no input array
  is ever written to.

The detector's own hostile inputs (``PhaseDetector``) are in ``tests/test_demod_errors.py``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import selfsense
from hypothesis import given, settings
from hypothesis import strategies as st
from selfsense import (
    Adc,
    Biquad,
    CalibrationMap,
    Chain,
    Circuit,
    LowPass1,
    Pid,
    PidFlags,
    Supply,
    _core,
    identify_impedance,
    sim,
    solve_capacitance,
)
from selfsense.errors import AllocationError
from selfsense.pipeline import build_pipeline, records

MAX = np.finfo(np.float64).max
HOSTILE = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 5e-324, 1e-300, 1e300, MAX, -MAX]
# the selfsense classes are ValueErrors and TypeErrors, and an output that cannot be stored
# is an AllocationError (a MemoryError) naming the parameter
ALLOWED = (ValueError, TypeError, AllocationError)


def names(param: str) -> re.Pattern[str]:
    """The message names the parameter as a word (``q``, not ``quantize``)."""
    return re.compile(rf"(?<![A-Za-z_]){re.escape(param)}(?![A-Za-z_])")


def call(what: str, fn: Callable, *args: Any, **kwargs: Any) -> tuple[Any, BaseException | None]:
    """Run ``fn``; return ``(result, None)`` or ``(None, error)`` for an allowed error.
    A Rust panic, or any other exception type, fails the test."""
    try:
        return fn(*args, **kwargs), None
    except ALLOWED as e:
        assert str(e), f"{what}: empty error message ({type(e).__name__})"
        return None, e
    except BaseException as e:  # noqa: BLE001 - PanicException derives from BaseException
        if type(e).__name__ == "PanicException":
            pytest.fail(f"{what}: Rust panic escaped: {e!r}")
        raise


def assert_names(what: str, err: BaseException, params: set[str]) -> None:
    msg = str(err)
    assert any(names(p).search(msg) for p in params), (
        f"{what}: message does not name {sorted(params)}: {msg!r}"
    )


def label(v: float) -> str:
    return repr(float(v))


# ===================================================================== scalar sweeps
# Each entry: a baseline of valid keyword arguments, a factory, the names an error about
# each parameter may give (a pair's bounds are reported by either name), and a use of the
# accepted object that checks the contract on ordinary input.

T = np.arange(64) / 64.0
SINE = np.sin(2 * np.pi * 3 * T)


def use_pid(p: Pid, kw: dict) -> None:
    r = p.run(np.ones_like(SINE), SINE, terms=True)
    u, flags = r["u"], r["flags"]
    assert not np.isnan(u).any(), f"NaN command from {kw}: {u}"
    held = (flags & PidFlags.NAN_HOLD) != 0
    lo, hi = kw.get("out_min", -math.inf), kw.get("out_max", math.inf)
    assert np.all(held | ((u >= lo) & (u <= hi))), f"command outside [{lo}, {hi}]"
    assert math.isfinite(p.integral) or math.isinf(p.integral) is False


def use_lowpass(f: LowPass1, kw: dict) -> None:
    x = SINE.copy()
    x[5] = math.nan
    y = f.process(x)
    assert np.isfinite(y).all(), f"LowPass1{kw} gave {y}"


def use_biquad(b: Biquad, kw: dict) -> None:
    x = SINE.copy()
    x[7] = math.nan
    y = b.process(x)
    assert np.isfinite(y).all(), f"Biquad{kw}: a NaN sample must be skipped, got {y}"


def use_calibration(m: CalibrationMap, kw: dict) -> None:
    x = np.array([1e-10, 2e-10, math.nan, 5e-10])
    y, err = call(f"CalibrationMap{kw}", m, x)
    if err is not None:
        # huge parameters: a finite input whose value overflows float64 is an error naming
        # x and the element, never a silent inf or NaN
        assert re.search(r"x: element [013] is finite but its result overflows", str(err)), (
            f"{kw}: {err}"
        )
        for v in (1e-10, 2e-10, 5e-10):
            r, e = call(f"CalibrationMap{kw}({v})", m, v)
            assert (e is None and math.isfinite(r)) or "overflows" in str(e), f"{kw}({v}): {r} {e}"
        return
    y = np.asarray(y)
    assert np.isnan(y[2]), f"NaN in gave {y[2]}"
    assert np.isfinite(np.delete(y, 2)).all(), f"{kw}: non-finite value from finite input: {y}"


PID = dict(kp=1.0, ki=0.5, kd=0.01, dt=0.01)
SWEEPS = [
    (
        "Pid",
        lambda **k: Pid(**k),
        PID,
        {
            "kp": {"kp"},
            "ki": {"ki"},
            "kd": {"kd"},
            "dt": {"dt"},
            "tf": {"tf"},
            "b": {"b"},
            "c": {"c"},
            "out_min": {"out_min", "out_max"},
            "out_max": {"out_max"},
            "int_min": {"int_min", "int_max"},
            "int_max": {"int_max"},
            "slew": {"slew"},
            "tt": {"tt"},
        },
        use_pid,
    ),
    (
        "LowPass1",
        lambda **k: LowPass1(**k),
        dict(cutoff=10.0, dt=1e-3),
        {"cutoff": {"cutoff"}, "dt": {"dt"}},
        use_lowpass,
    ),
    *[
        (
            f"Biquad.{kind}",
            getattr(Biquad, kind),
            dict(f0=100.0, q=0.7, fs=1e3),
            {"f0": {"f0"}, "q": {"q", "f0"}, "fs": {"fs", "f0"}},
            use_biquad,
        )
        for kind in ("lowpass", "highpass", "bandpass", "notch")
    ],
    (
        "CalibrationMap.polynomial",
        lambda **k: CalibrationMap.polynomial([k["c0"], k["c1"]], k["centre"], k["scale"]),
        dict(c0=0.0, c1=1e8, centre=0.0, scale=1.0),
        {"c0": {"coeffs"}, "c1": {"coeffs"}, "centre": {"centre"}, "scale": {"scale"}},
        use_calibration,
    ),
    (
        "CalibrationMap.exponential",
        lambda **k: CalibrationMap.exponential(**k),
        dict(a=0.0, b=1.0, c=1.0, centre=2e-10, scale=1e-10),
        {
            "a": {"a", "b", "c"},
            "b": {"a", "b", "c"},
            "c": {"a", "b", "c"},
            "centre": {"centre"},
            "scale": {"scale"},
        },
        use_calibration,
    ),
    (
        "CalibrationMap.monotone",
        lambda **k: CalibrationMap.monotone([k["x0"], 3e-10, 6e-10], [0.0, k["y1"], 2.0]),
        dict(x0=1e-10, y1=1.0),
        {"x0": {"x", "y"}, "y1": {"y"}},
        use_calibration,
    ),
    (
        "Circuit",
        lambda **k: Circuit(**k),
        dict(rm=31.1e3, ct=220e-12, rs=1.0, rp=math.inf),
        {"rm": {"rm"}, "ct": {"ct"}, "rs": {"rs"}, "rp": {"rp"}},
        None,
    ),
    (
        "Supply",
        lambda **k: Supply(**k),
        dict(rps=70.7, rpp=6.4e9, cf=3e-9),
        {"rps": {"rps"}, "rpp": {"rpp"}, "cf": {"cf"}},
        None,
    ),
]
SWEEP_CASES = [(name, p, v) for name, _, base, params, _ in SWEEPS for p in params for v in HOSTILE]


@pytest.mark.parametrize(
    "name, param, value", SWEEP_CASES, ids=[f"{n}-{p}={label(v)}" for n, p, v in SWEEP_CASES]
)
def test_bad_scalar_parameters(name: str, param: str, value: float) -> None:
    _, factory, base, params, use = next(s for s in SWEEPS if s[0] == name)
    kw = base | {param: value}
    obj, err = call(f"{name}({param}={value})", factory, **kw)
    if err is not None:
        assert_names(f"{name}({param}={value})", err, params[param])
    elif use is not None:
        use(obj, kw)


CHAIN = ("gain", "attenuation", "cutoff", "q", "offset", "bits", "v_min", "v_max")
CHAIN_OK = (1.0, 0.1, 10e3, 0.7071, 1.25, 12, 0.0, 2.5)


@pytest.mark.parametrize("i", range(len(CHAIN)), ids=CHAIN)
@pytest.mark.parametrize("value", HOSTILE + [2**40, -3, 0, 33], ids=label)
def test_bad_chain_fields(i: int, value: float) -> None:
    c = list(CHAIN_OK)
    if CHAIN[i] == "bits":  # an integer field
        if not (math.isfinite(value) and abs(value) < 2**62):
            pytest.skip("bits is an integer field")
        value = int(value)
    c[i] = value
    what = f"Chain({CHAIN[i]}={value})"
    chain, err = call(what, _chain, tuple(c))
    if err is not None:
        # v_min is reported against v_max (v_min < v_max), the gain product by attenuation
        assert_names(what, err, {CHAIN[i], "v_max", "attenuation"})
        return
    h, err = call(what, chain.response, np.array([1.0, 1e3, 1e9]))
    assert err is None and not np.isnan(h).any(), f"{what}: response {h}"
    v, err = call(what, chain.quantize, np.array([-1e300, 0.0, 1.0, math.nan, 1e300]))
    assert err is None, err


def _chain(c: tuple) -> Chain:
    *fields, bits, v_min, v_max = c
    return Chain(*fields, Adc(bits, v_min, v_max))


SIM_BASE = {**sim.seed_board().to_dict(), "board": sim.seed_board().board.to_dict()}
SIM_LEAVES = (
    [("substeps",), ("offset",), ("board", "fs"), ("board", "f"), ("board", "amplitude")]
    + [
        ("board", part, k)
        for part in ("circuit", "supply", "clamp")
        for k in SIM_BASE["board"][part]
    ]
    + [("board", "vm", k) for k in SIM_BASE["board"]["vm"] if k != "adc"]
    + [("board", "vm", "adc", k) for k in SIM_BASE["board"]["vm"]["adc"]]
    + [("noise", k) for k in ("amp_density", "lf_cutoff", "supply_scale", "ripple_frequency")]
    + [("supply", "gain")]
)


def sim_config(path: tuple[str, ...], value: Any) -> dict:
    import copy

    d = copy.deepcopy(SIM_BASE)
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return d


@pytest.mark.parametrize("path", SIM_LEAVES, ids=[".".join(p) for p in SIM_LEAVES])
@pytest.mark.parametrize("value", HOSTILE, ids=label)
def test_bad_simulator_configuration(path: tuple[str, ...], value: float) -> None:
    what = f"Simulator({'.'.join(path)}={value})"
    if path[-1] in ("substeps", "bits"):
        value = int(value) if math.isfinite(value) and abs(value) < 2**62 else value
    s, err = call(what, _core.Simulator, sim_config(path, value))
    if err is not None:
        alias = {
            "v_min": {"v_max"},
            "attenuation": {"attenuation"},
            "rs": {"rs"},
            "rps": {"rs", "rps"},
            "v": {"clamp_v"},
            "r": {"clamp_r"},
            "amplitude": {"amplitude", "tones"},
        }
        assert_names(what, err, {path[-1]} | alias.get(path[-1], set()))
        return
    out, err = call(what, s.process, 50, 0.5, 200e-12)
    if err is not None:
        # parameters outside the integrator's numeric range: reported, never silent
        assert_names(what, err, {"config"})
        return
    codes, _ = out
    top = 2 ** sim_config(path, value)["board"]["vm"]["adc"]["bits"] - 1
    assert codes.shape == (50, 2) and int(codes[:, 1].max()) <= top
    assert all(math.isfinite(v) for v in s.state), f"{what}: state {s.state}"


# ====================================================== pipeline: parameters and stream
CIRCUIT, SUPPLY = Circuit.authors_board(), Supply.authors_firmware()


def stream(n: int = 2000, fs: float = 40e3, f: float = 1e3) -> np.ndarray:
    vm = selfsense.forward(np.array([200e-12]), CIRCUIT, SUPPLY, f, 12.0).vm[0]
    e = np.exp(2j * np.pi * f * np.arange(n) / fs)
    return np.stack([12 * e.real, (vm * e).real], axis=1)


def check_records(rec: np.ndarray, with_pid: bool) -> None:
    r = records(rec)
    bad = r["solve_status"] != 0
    assert np.isnan(r["ca"][bad]).all(), "failed windows must carry NaN"
    assert not np.isnan(r["ca"][~bad]).any(), "NaN capacitance under status OK"
    if with_pid:
        assert not np.isnan(r["command"]).any(), "NaN command from the controller"


PIPE_PARAMS = ["f", "fs", "filter_cutoff", "kp", "ki", "out_max", "extra_tone"]


@pytest.mark.parametrize("param", PIPE_PARAMS)
@pytest.mark.parametrize("value", HOSTILE, ids=label)
def test_bad_pipeline_parameters(param: str, value: float) -> None:
    kw: dict[str, Any] = dict(f=1e3, fs=40e3, filter_cutoff=50.0)
    pid = dict(kp=1.0, ki=10.0, kd=0.0, out_min=0.0, out_max=10.0)
    extra: tuple[float, ...] = ()
    if param in pid:
        pid[param] = value
    elif param == "extra_tone":
        extra = (value,)
    else:
        kw[param] = value
    what = f"build_pipeline({param}={value})"
    p, err = call(
        what,
        build_pipeline,
        kw["f"],
        kw["fs"],
        400,
        circuit=CIRCUIT,
        supply=SUPPLY,
        filter_cutoff=kw["filter_cutoff"],
        pid=pid,
        extra_tones=extra,
    )
    if err is not None:
        alias = {
            "fs": {"fs", "f"},
            "kp": {"kp"},
            "out_max": {"out_max"},
            "extra_tone": {"f", "tones"},
        }
        assert_names(what, err, alias.get(param, {param}))
        return
    p.setpoint = 1.0
    rec, err = call(what, p.process, stream())
    assert err is None, f"{what}: a finite stream was refused: {err}"
    check_records(rec, with_pid=True)


@pytest.mark.parametrize("setpoint", HOSTILE, ids=label)
def test_bad_setpoint_and_integral_keep_the_command_finite(setpoint: float) -> None:
    p = build_pipeline(
        1e3, 40e3, 400, circuit=CIRCUIT, supply=SUPPLY, pid=dict(kp=1.0, ki=10.0, kd=0.0)
    )
    for attr in ("setpoint", "integral"):
        _, err = call(attr, setattr, p, attr, setpoint)
        if err is not None:
            assert_names(attr, err, {attr, "r", "v"})
    check_records(p.process(stream()), with_pid=True)


# ============================================================== the array zoo
def zoo(base: np.ndarray) -> list[tuple[str, Any, bool]]:
    """``(label, array, same_values)``: views of ``base`` in other layouts (same values),
    then hostile arrays (``same_values`` False)."""
    ro = base.copy()
    ro.setflags(write=False)
    doubled = np.repeat(base, 2, axis=0)
    out: list[tuple[str, Any, bool]] = [
        ("read-only", ro, True),
        ("strided", doubled[::2], True),
        ("reversed-reversed", base[::-1][::-1], True),
        ("fortran", np.asfortranarray(base), True),
        # (a list of rows is a list of channels to the detector and the pipeline)
        ("list", base.tolist(), base.ndim == 1),
    ]
    nan = base.astype(np.result_type(base, np.float64), copy=True)
    nan.flat[len(nan.flat) // 2] = math.nan
    inf = nan.copy()
    inf.flat[len(inf.flat) // 2] = math.inf
    out += [
        ("nan", nan, False),
        ("inf", inf, False),
        ("empty", base[:0], False),
        ("reversed", base[::-1], False),
        ("huge-broadcast", np.broadcast_to(base.flat[0], (200_000,) + base.shape[1:]), False),
        ("giant-trailing", np.broadcast_to(base.flat[0], (1, 2**40)), False),
        ("0-d", np.array(base.flat[0]), False),
        ("3-d", base[None, ...], False),
        ("bool", np.ones(base.shape, bool), False),
        ("object", np.array([object()] * len(base.flat)).reshape(base.shape), False),
        ("str", np.full(base.shape, "1.0"), False),
        ("float16", np.real(base).astype(np.float16), False),
        ("complex", base.astype(np.complex128) + 1j, False),
        ("int8", np.ones(base.shape, np.int8), False),
        ("big-endian", base.astype(base.dtype.newbyteorder(">")), False),
        ("ragged", [[1.0, 2.0], [3.0]], False),
        ("none", None, False),
    ]
    return out


def same_result(a: Any, b: Any) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same_result(a[k], b[k]) for k in a)
    if isinstance(a, CalibrationMap):
        return a.kind == b.kind and same_result(a.params, b.params)
    if isinstance(a, (list, tuple)) and not a:
        return a == b
    if isinstance(a, tuple):
        return len(a) == len(b) and all(same_result(x, y) for x, y in zip(a, b, strict=True))
    if a is None or b is None:
        return a is b
    if hasattr(a, "__dataclass_fields__"):
        return all(same_result(getattr(a, k), getattr(b, k)) for k in a.__dataclass_fields__)
    if isinstance(a, np.ndarray) and a.dtype.names:  # structured records: field by field
        return a.dtype == b.dtype and all(same_result(a[k], b[k]) for k in a.dtype.names)
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


def vm_phasors(n: int = 8) -> np.ndarray:
    return selfsense.forward(np.linspace(100e-12, 1e-9, n), CIRCUIT, SUPPLY, 1e3, 12.0).vm


F3 = np.array([500.0, 1e3, 2e3])
ZT = np.array([[1e3 + 1 / (2j * np.pi * f * 300e-12) for f in F3]] * 4)
ARRAY_ENTRIES: list[
    tuple[str, str, np.ndarray, Callable[[Any], Any], Callable[[Any, Any], None] | None]
] = [
    # (label, parameter, canonical array, call with the array, check of an accepted result)
    (
        "solve_capacitance.vm",
        "vm",
        vm_phasors(),
        lambda a: solve_capacitance(12.0, a, CIRCUIT, SUPPLY, 1e3, full=True),
        None,
    ),
    (
        "solve_capacitance.vnet",
        "vnet",
        np.full(8, 12.0 + 0j),
        lambda a: solve_capacitance(a, vm_phasors(), CIRCUIT, SUPPLY, 1e3, full=True),
        None,
    ),
    (
        "forward.ca",
        "ca",
        np.linspace(100e-12, 1e-9, 8),
        lambda a: selfsense.forward(a, CIRCUIT, SUPPLY, 1e3),
        None,
    ),
    ("identify_impedance.zt", "zt", ZT, lambda a: identify_impedance(F3, a), None),
    ("identify_impedance.f", "f", F3, lambda a: identify_impedance(a, ZT), None),
    (
        "identify_impedance.sigma",
        "sigma",
        np.full(3, 10.0),
        lambda a: identify_impedance(F3, ZT, sigma=a),
        None,
    ),
    (
        "CalibrationMap",
        "x",
        np.linspace(1e-10, 1e-9, 16),
        lambda a: CalibrationMap.polynomial([0.0, 1e8])(a),
        None,
    ),
    (
        "CalibrationMap.monotone.x",
        "x",
        np.array([1e-10, 2e-10, 5e-10]),
        lambda a: CalibrationMap.monotone(a, [0.0, 1.0, 2.0]),
        None,
    ),
    ("LowPass1.process", "x", SINE.copy(), lambda a: LowPass1(10.0, 1e-3).process(a), None),
    (
        "Biquad.process",
        "x",
        SINE.copy(),
        lambda a: Biquad.lowpass(10.0, 0.7, 100.0).process(a),
        None,
    ),
    (
        "Pid.run.measurement",
        "measurement",
        SINE.copy(),
        lambda a: Pid(1.0, 0.5, 0.0, 0.01).run(1.0, a),
        None,
    ),
    (
        "Pid.run.setpoint",
        "setpoint",
        SINE.copy(),
        lambda a: Pid(1.0, 0.5, 0.0, 0.01).run(a, SINE),
        None,
    ),
    (
        "Pipeline.process",
        "x",
        stream(800),
        lambda a: build_pipeline(1e3, 40e3, 400, circuit=CIRCUIT, supply=SUPPLY).process(a),
        None,
    ),
    (
        "Simulator.process.ca",
        "ca",
        np.full(16, 200e-12),
        lambda a: _core.Simulator(SIM_BASE).process(16, 0.0, a),
        None,
    ),
    ("Chain.deembed", "codes", vm_phasors(), lambda a: _chain(CHAIN_OK).deembed(a, 1e3), None),
]
ZOO_CASES = [(e[0], z[0]) for e in ARRAY_ENTRIES for z in zoo(e[2])]


def judge_result(entry: str, result: Any) -> None:
    """NaNs in an accepted result must be explained by a status."""
    status = getattr(result, "status", None)
    if status is not None and hasattr(result, "ca"):
        ca, status = np.asarray(result.ca), np.asarray(status)
        assert np.isnan(ca[status != 0]).all() and not np.isnan(ca[status == 0]).any(), entry
    if entry == "Pipeline.process":
        check_records(result, with_pid=False)
    if entry.startswith("Pid.run"):
        assert not np.isnan(result["u"]).any(), f"{entry}: NaN command"


@pytest.mark.parametrize("entry, variant", ZOO_CASES, ids=[f"{e}-{v}" for e, v in ZOO_CASES])
def test_array_zoo(entry: str, variant: str) -> None:
    _, param, base, fn, _ = next(e for e in ARRAY_ENTRIES if e[0] == entry)
    arr, same_values = next((a, s) for lab, a, s in zoo(base) if lab == variant)
    numeric = isinstance(arr, np.ndarray) and arr.dtype.kind in "biufc"
    # (a zero-stride broadcast view is read-only: nothing could write to it)
    before = np.array(arr, copy=True) if numeric and 0 not in arr.strides else None
    what = f"{entry}({variant})"
    result, err = call(what, fn, arr)
    if before is not None:
        assert np.array_equal(np.asarray(arr), before, equal_nan=True), (
            f"{what}: the input was written to"
        )
    if err is not None:
        assert not same_values, f"{what}: a valid layout was refused: {err}"
        alias = {"Chain.deembed": {"phasor_codes"}, "CalibrationMap.monotone.x": {"x", "y"}}.get(
            entry, set()
        )
        assert_names(what, err, {param} | alias)
        return
    judge_result(entry, result)
    if same_values:
        want, err = call(entry, fn, base.copy())
        assert err is None and same_result(result, want), (
            f"{what}: differs from the contiguous float64 result"
        )


# =================================================== the same array as input and output
def test_pid_run_output_buffer_aliasing_an_input_is_refused() -> None:
    m = SINE.copy()
    keep = m.copy()
    for kw in (dict(measurement=m), dict(measurement=SINE.copy(), setpoint=m)):
        kw.setdefault("setpoint", 1.0)
        _, err = call("Pid.run(out=input)", Pid(1.0, 0.5, 0.0, 0.01).run, terms=False, out=m, **kw)
        assert err is not None, "an output buffer that is also an input was accepted"
        assert_names("Pid.run(out=input)", err, {"out"})
        assert np.array_equal(m, keep), "the refused call wrote to the buffer"


@pytest.mark.parametrize("variant", ["read-only", "strided", "float32", "wrong-length", "2-d"])
def test_pid_run_bad_output_buffers_are_named(variant: str) -> None:
    buf = {
        "read-only": np.zeros(64),
        "strided": np.zeros(128)[::2],
        "float32": np.zeros(64, np.float32),
        "wrong-length": np.zeros(63),
        "2-d": np.zeros((64, 1)),
    }[variant]
    if variant == "read-only":
        buf.setflags(write=False)
    _, err = call(variant, Pid(1.0, 0.5, 0.0, 0.01).run, 1.0, SINE, terms=False, out=buf)
    assert err is not None, f"{variant} output buffer accepted"
    assert_names(variant, err, {"out"})


def test_the_same_phasor_array_as_vnet_and_vm_is_a_status_not_an_error() -> None:
    v = vm_phasors()
    sol = solve_capacitance(v, v, CIRCUIT, SUPPLY, 1e3, full=True)
    assert (np.asarray(sol.status) == selfsense.SolveStatus.VM_NOT_BELOW_VNET).all()
    assert np.isnan(np.asarray(sol.ca)).all()


# ============================================================ hypothesis sweeps
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
pos = st.one_of(st.floats(1e-15, 1e15), floats)


@settings(deadline=None)
@given(
    st.lists(st.tuples(floats, floats, floats, floats), min_size=0, max_size=12),
    pos,
    pos,
    pos,
    st.sampled_from(["phasor", "a1_exact", "a1", "a1_printed"]),
)
def test_solve_any_phasors_and_circuit(rows, rm, ct, f, method) -> None:
    circuit, err = call("Circuit", Circuit, rm=rm, ct=ct, rs=1.0)
    if err is not None:
        assert_names("Circuit", err, {"rm", "ct"})
        return
    vnet = np.array([complex(a, b) for a, b, _, _ in rows], complex)
    vm = np.array([complex(c, d) for _, _, c, d in rows], complex)
    sol, err = call(
        "solve", solve_capacitance, vnet, vm, circuit, SUPPLY, f, method=method, full=True
    )
    if err is not None:
        assert_names("solve", err, {"f"})
        return
    judge_result("solve", sol)


@settings(deadline=None)
@given(
    st.lists(floats, min_size=2, max_size=5),
    st.lists(st.tuples(floats, floats), min_size=0, max_size=10),
    st.one_of(st.none(), floats),
)
def test_identify_any_tones_and_impedances(f, z, sigma) -> None:
    k = len(f)
    zt = np.array([complex(a, b) for a, b in z][: (len(z) // k) * k], complex).reshape(-1, k)
    res, err = call(
        "identify", identify_impedance, f, zt, None if sigma is None else np.full(k, sigma)
    )
    if err is not None:
        assert_names("identify", err, {"f", "zt", "sigma"})
        return
    judge_result("identify", res)
    ok = np.asarray(res.status) == 0
    assert np.isfinite(np.asarray(res.cov)[ok]).all(), "status OK with a non-finite covariance"


@settings(deadline=None, max_examples=40)
@given(st.lists(st.tuples(floats, floats), min_size=0, max_size=900), st.booleans())
def test_pipeline_any_stream(frames, int16) -> None:
    p = build_pipeline(
        1e3,
        40e3,
        100,
        circuit=CIRCUIT,
        supply=SUPPLY,
        filter_cutoff=20.0,
        pid=dict(kp=1.0, ki=5.0, kd=0.0),
    )
    p.setpoint = 1e-10
    x = np.array(frames, float).reshape(-1, 2)
    if int16:
        x = np.clip(np.nan_to_num(x), -32768, 32767).astype(np.int16)
    seen = p.samples_seen
    rec, err = call("Pipeline.process", p.process, x)
    if err is not None:
        assert_names("Pipeline.process", err, {"x"})
        assert p.samples_seen == seen, "a rejected block changed the pipeline"
        return
    check_records(rec, with_pid=True)
