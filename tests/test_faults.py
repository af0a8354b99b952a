"""Faults the field sees: each simulated on the circuit simulator
(`selfsense.sim.faults`), detected by the pipeline's health monitor within one output window of
its onset with the right bit, the safe state reached under control, and no alarm on clean
streams of the seed and upgrade set-ups with noise and HV drive on."""

import ast
import inspect
import math
import pickle

import numpy as np
import pytest
from selfsense import SelfsenseError
from selfsense.health import Fault, HealthConfig, fault_counts
from selfsense.pipeline import records
from selfsense.sim import faults

ELECTRODE_RISE = 20e3  # Ω: the Rs rise the electrode scenario calls a fault


def _health(name: str) -> HealthConfig:
    return (
        HealthConfig(rs_rise=ELECTRODE_RISE) if name == "electrode degradation" else HealthConfig()
    )


def _first(words: np.ndarray, bit: Fault) -> int:
    hits = np.flatnonzero(words & bit)
    assert hits.size, f"{bit.name} never raised"
    return int(hits[0])


CASES = (
    [(name, "seed", {}) for name in faults.SCENARIOS]
    + [
        (name, "upgrade", {})
        for name in (
            "open circuit",
            "short",
            "ADC clipping",
            "stuck channel",
            "lost samples",
            "HV step transient",
            "charge drift",
            "electrode (one tone)",
        )
    ]
    + [("breakdown", "upgrade", dict(rp=1e5, hv=20.0))]
)  # tan δ = 1.06 at 10 kHz and 150 pF


@pytest.mark.parametrize("name,board_name,kw", CASES, ids=[f"{b}-{n}" for n, b, _ in CASES])
def test_each_fault_is_detected_within_one_window_with_its_bit(name, board_name, kw):
    fn = faults.SCENARIOS[name]
    s = fn(**kw) if name == "electrode degradation" else fn(board_name, **kw)
    r = s.run(s.pipeline(health=_health(name)))
    w = r["faults"]
    n = s.window_length
    first = _first(w, s.fault)
    k0 = s.onset // n  # the window the fault starts in
    allowed_before = Fault(0)
    if name == "charge drift":
        # observable once the command has been at 0 V for drift_settle
        k0 = (s.onset + int(HealthConfig().drift_settle * s.config.fs)) // n - 1
        allowed_before = Fault.HV_TRANSIENT  # the pulse's own HV steps
    else:
        # the pipeline reacts in the window the fault starts in (its bit, or HV_TRANSIENT
        # when the fault's own step makes that window's phasors untrustworthy) ...
        assert w[k0] & (s.fault | Fault.HV_TRANSIENT), (name, Fault.names(w[k0]))
    # ... and names the fault by the next window at the latest (a leak: once two
    # consecutive windows after its own junction step are clean, the DC balance's need)
    late = 2 if name == "partial leak" else 1
    early = 0
    if name == "electrode degradation":
        # a ramp crossing a threshold: the window before the crossing already has
        # Rs = 20 000.7 Ω against the 20 kΩ threshold, within the identification's
        # ≈ 0.5 % error, so it may be flagged one window early
        early = 1
    assert k0 - early <= first <= k0 + late, (
        f"{name}: first {Fault.names(w[first])} in window {first}, onset in {k0}"
    )
    before = w[: s.onset // n - early] & ~Fault.SAFE_STATE
    assert fault_counts(before & ~allowed_before) == {}, name
    # the bit stays raised while the fault lasts (a leak while the simulated supply, which
    # reaches the transducer at DC only through its 6.4 GΩ bleeder, still feeds it: 30 MΩ
    # discharges Cf + Ca in ≈ 0.11 s)
    end = s.intervals[0][1] if name != "partial leak" else s.onset + int(0.1 * s.config.fs)
    assert np.all(w[first : end // n] & s.fault), name
    if name == "electrode (one tone)":
        assert not np.any(w & Fault.BREAKDOWN), "a one-tone Rs rise under HV is not a breakdown"


def test_breakdown_flag_clears_after_clear_windows_once_healed():
    s = faults.breakdown(duration=0.8, onset=0.2, heal=0.2)
    for clear in (3, 10):
        w = s.run(s.pipeline(health=HealthConfig(clear_windows=clear)))["faults"]
        healed = s.intervals[0][1] // s.window_length  # first window after the fault
        bd = (w & Fault.BREAKDOWN) != 0
        last = int(np.flatnonzero(bd)[-1])
        # the bit clears on the clear-th clean window (the healing window may still fire)
        assert healed - 1 + clear - 1 <= last <= healed + clear - 1, (clear, last, healed)
        assert bd[s.onset // s.window_length + 1 : healed].all()  # (onset window: its step)
        assert not bd[last + 1 :].any()


def test_lost_samples_keep_the_phase_reference():
    s = faults.lost_samples(duration=0.4, onset=0.2, lost=1234)
    full = faults.clean(duration=0.4)  # the same stream with nothing dropped
    r = s.run(s.pipeline(health=HealthConfig(clear_windows=1)))
    ref = full.run(full.pipeline(health=HealthConfig(clear_windows=1)))
    n = s.window_length
    k0, k1 = s.intervals[0]
    assert len(r["ca"]) == len(ref["ca"])
    lost = (r["faults"] & Fault.LOST_SAMPLES) != 0
    overlap = (r["start"] < k1) & (r["start"] + n > k0)
    np.testing.assert_array_equal(lost, overlap)
    # windows wholly after the gap see exactly the samples at exactly their absolute phase
    after = np.flatnonzero(r["start"] >= k1)
    np.testing.assert_allclose(r["vm"][after], ref["vm"][after], rtol=1e-12)
    np.testing.assert_allclose(r["ca"][after], ref["ca"][after], rtol=1e-12)
    assert fault_counts(r["faults"][after]) == {}
    assert fault_counts(r["faults"][~overlap]) == {}


@pytest.mark.parametrize("board_name,duration", [("seed", 10.0), ("upgrade", 2.0)])
@pytest.mark.parametrize("drive", [(0.5, 2500.0), (5.0, 1000.0)], ids=["0.5Hz", "5Hz"])
def test_no_alarm_on_clean_streams_with_noise_and_hv(board_name, duration, drive):
    f, swing = drive
    s = faults.clean(board_name, duration, seed=7, f=f, swing=swing)
    r = s.run(s.pipeline(health=HealthConfig()))
    assert len(r["faults"]) == int(duration * s.config.fs) // s.window_length
    assert fault_counts(r["faults"]) == {}


def test_the_monitor_does_not_change_the_records():
    s = faults.clean("seed", 1.0, seed=1)
    on = s.run(s.pipeline(health=HealthConfig()))
    off = s.run(s.pipeline())
    assert not off["faults"].any()
    for k in ("vnet", "vm", "ca", "rs", "x", "x_filtered"):
        np.testing.assert_array_equal(on[k], off[k])


def _type_checking_names(module, cls: str) -> list[str]:
    """The member names class ``cls`` of ``module`` declares for type checkers."""
    tree = ast.parse(inspect.getsource(module))
    body = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls).body
    block = next(n for n in body if isinstance(n, ast.If))  # ``if TYPE_CHECKING:``
    return [n.target.id for n in block.body if isinstance(n, ast.AnnAssign)]


def test_fault_is_the_cores_bits():
    from selfsense import _core, health

    assert [(f.name, f.value) for f in Fault] == list(_core.FAULT_BITS)
    # the names type checkers see and the docstring documents are the core's
    names = [n for n, _ in _core.FAULT_BITS]
    assert _type_checking_names(health, "Fault") == names
    documented = [
        ln.strip()
        for ln in Fault.__doc__.splitlines()
        if ln.startswith("    ") and ln.strip().isupper()
    ]
    assert documented == names
    assert (
        pickle.loads(pickle.dumps(Fault.OPEN | Fault.SAFE_STATE)) == Fault.OPEN | Fault.SAFE_STATE
    )


def test_health_config_is_the_cores_defaults():
    """Every field of HealthConfig is a default of the core and back, by the names the
    binding's health parser reads and writes (a pipeline's pickled health dict), and the
    core validates them."""
    import dataclasses

    from selfsense import _core

    core = _core.health_defaults()
    assert {f.name for f in dataclasses.fields(HealthConfig)} == set(core)
    mine = HealthConfig().to_dict()
    assert mine == core
    assert {k: type(v) for k, v in mine.items()} == {k: type(v) for k, v in core.items()}
    s = faults.breakdown()
    kw = s.pipeline(health=HealthConfig()).__getnewargs_ex__()[1]
    assert kw["health"] == core  # parsed, validated and written back under the same names
    with pytest.raises(SelfsenseError, match="clip_fraction"):
        s.pipeline(health=HealthConfig(clip_fraction=0.0))


@pytest.mark.parametrize("fault", ["open circuit", "breakdown", "short"])
def test_safe_state_under_control(fault):
    cfg = HealthConfig(ramp_rate=2e4, latch=False, clear_windows=10)
    run = faults.closed_loop(fault, duration=1.0, onset=0.5, heal=0.2, health=cfg)
    k, dt = run.onset, run.dt
    # tracking before the fault, no alarm
    assert fault_counts(run.faults[:k]) == {}
    assert np.all(np.abs(run.ca[k - 10 : k] / 600e-12 - 1) < 0.02)
    # the onset window is flagged and the controller held (its own HV_TRANSIENT) or safe;
    # the safe state is reached by the next window, with a safe-mask bit
    assert run.faults[k] & (Fault.SAFE_STATE | Fault.HV_TRANSIENT)
    safe = (run.faults & Fault.SAFE_STATE) != 0
    ks = int(np.flatnonzero(safe)[0])
    assert k <= ks <= k + 1 and run.faults[ks] & cfg.safe_mask
    if ks > k:
        assert run.command[k] == run.command[k - 1]  # held through the transient window
    # the command ramps to zero at ramp_rate and stays there; the integrator is frozen
    u0 = run.command[ks - 1]
    steps = int(math.ceil(u0 / (cfg.ramp_rate * dt)))
    want = np.maximum(0.0, u0 - cfg.ramp_rate * dt * np.arange(1, steps + 3))
    np.testing.assert_allclose(run.command[ks : ks + steps + 2], want, atol=1e-9)
    frozen = run.integral[k:][safe[k:]]
    assert np.all(frozen == run.integral[k - 1])
    # auto-recovery: safe ends clear_windows after the fault's last window, from 0 V
    last_safe = int(np.flatnonzero(safe)[-1])
    assert run.heal - 1 + cfg.clear_windows - 1 <= last_safe <= run.heal + cfg.clear_windows
    assert run.command[last_safe + 1] == 0.0  # the bumpless step starts from the ramped command
    assert np.nanmax(run.command[last_safe + 2 :]) > 100.0  # and the loop drives again


def test_latched_safe_state_holds_until_cleared():
    cfg = HealthConfig(latch=True)
    run = faults.closed_loop("open circuit", duration=1.0, onset=0.3, heal=0.1, health=cfg)
    assert np.all(run.faults[run.onset + 1 :] & Fault.SAFE_STATE)
    assert np.all(run.command[run.onset + 20 :] == 0.0)


def test_clear_latch_leaves_the_safe_state():
    s = faults.open_circuit(duration=0.4, onset=0.2)
    pipe = s.pipeline(health=HealthConfig(latch=True))
    r = s.run(pipe)
    assert pipe.safe and r["faults"][-1] & Fault.SAFE_STATE
    pipe.clear_latch()
    assert not pipe.safe
    # re-entered at once while the transducer stays open
    w = records(pipe.process(s.codes[-s.window_length :]))["faults"]
    assert w[-1] & Fault.OPEN and w[-1] & Fault.SAFE_STATE and pipe.safe


@pytest.mark.parametrize(
    "key,value",
    [
        ("clip_fraction", 0.0),
        ("stuck_span", -1.0),
        ("max_tan_delta", 0.0),
        ("clear_windows", 0),
        ("ramp_rate", -5.0),
        ("open_ca", math.nan),
        ("stuck_periods", 0.0),
        ("tail_periods", -1.0),
        ("tail_residual", 0.0),
        ("leak_conductance", math.nan),
        ("leak_charge", -0.1),
        ("leak_current", math.inf),
        ("leak_windows", 33),
        ("leak_windows", 0),
        ("dc_loss_fraction", 1.0),
    ],
)
def test_bad_health_configuration_names_the_parameter(key, value):
    s = faults.clean(duration=0.05)
    with pytest.raises(SelfsenseError, match=key):
        s.pipeline(health={key: value})
    with pytest.raises(ValueError, match="unknown parameter"):
        s.pipeline(health={"clip_fractoin": 0.1})


def test_fault_word_decodes():
    assert Fault.names(int(Fault.BREAKDOWN | Fault.SAFE_STATE)) == ["BREAKDOWN", "SAFE_STATE"]
    assert fault_counts(np.array([0, 64, 64 | 16, 0])) == {"OPEN": 1, "BREAKDOWN": 2}
    d = HealthConfig().to_dict()
    assert d["safe_mask"] == int(
        Fault.CLIPPED | Fault.STUCK | Fault.OPEN | Fault.SHORT | Fault.BREAKDOWN
    )


def test_module_examples_run():
    import doctest

    import selfsense.health

    for mod in (selfsense.health, faults):
        res = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
        assert res.attempted and not res.failed, mod.__name__
