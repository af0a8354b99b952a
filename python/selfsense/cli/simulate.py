"""Simulate a scenario (board, supply, transducer, HV waveform, duration, rates) with the
circuit simulator and write what the board's ADC would record as a recording file, ready
for ``selfsense estimate``.

The scenario comes from flags or a TOML file (``--scenario``) with the same keys, e.g.::

    board = "seed"             # "seed" (40 kHz, 1 kHz sine) or "upgrade" (1 MHz, 10 kHz)
    supply = "trek"            # "ideal", "trek" or "emco"
    transducer = "peano"       # "peano", "folded", "dea", "arm" or "capacitor"
    load_g = 200
    hv = "sine"                # "dc", "sine", "trapezoid", "ramp"
    hv_offset = 3500.0         # V
    hv_amplitude = 2500.0      # V
    hv_frequency = 0.5         # Hz
    duration = 4.0             # s
    noise = true

The transducer's mechanics are stepped under the commanded HV (at 1 kHz, interpolated to
the ADC rate) to give Ca(t); the circuit simulator then runs the board with that Ca(t) and
the HV command on the chosen supply model, block by block (long runs never sit whole in
memory). Output columns: ``codes`` (n, 2: Vnet, Vm ADC codes), ``ca_true`` (F);
metadata: fs, f, circuit, supply and both channels' chains (what ``estimate`` needs)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from selfsense.cli import _args
from selfsense.cli._args import check_number
from selfsense.cli._output import FIGURE_SUFFIXES, check_output, emit, progress, save_figure, table

HELP = "a scenario (board, supply, transducer, HV waveform) -> a recording of ADC codes"

DEFAULTS = dict(
    board="seed",
    supply="trek",
    transducer="peano",
    load_g=200.0,
    hv="sine",
    hv_offset=3500.0,
    hv_amplitude=2500.0,
    hv_frequency=0.5,
    duration=4.0,
    noise=True,
    capacitance=200e-12,
    seed=0,
)


#: The allowed values of the scenario's option keys.
CHOICES = {
    "supply": ["ideal", "trek", "emco"],
    "transducer": ["peano", "folded", "dea", "arm", "capacitor"],
    "hv": ["dc", "sine", "trapezoid", "ramp"],
}
_M = dict(maximum=_args.MAGNITUDE, minimum_value=-_args.MAGNITUDE)
#: The range of each numeric key (``check_number`` limits).
NUMBERS: dict[str, dict] = {
    "load_g": dict(minimum=0.0, exclusive=False, **_M),
    "capacitance": dict(minimum=0.0, **_M),
    "hv_offset": _M,
    "hv_amplitude": _M,
    "hv_frequency": dict(minimum=0.0, **_M),
    "duration": dict(minimum=0.0, **_M),
    "seed": dict(minimum=0, exclusive=False, integer=True, maximum=2**64 - 1),
}
#: Bytes per sample of the recording, by format (codes (2 x int32) and ca_true (float64);
#: a CSV row of 12-bit codes and a 17-digit float is about 30 characters, 48 bounds it).
BYTES_PER_SAMPLE = {".npz": 16, ".csv": 48}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "-o", "--output", default="simulation.npz", help="recording to write (.npz or .csv)"
    )
    p.add_argument("--scenario", help="TOML file with the keys below (flags override it)")
    p.add_argument(
        "--board",
        metavar="NAME|FILE",
        help="the set-up: a preset (seed: 40 kHz ADC, 1 kHz sine; upgrade: 1 MHz, 10 kHz; "
        "firmware_v4_collect, firmware_v4, firmware_v5) or a board file (.toml/.json)",
    )
    p.add_argument("--supply", choices=CHOICES["supply"], help="HV supply model (default trek)")
    p.add_argument(
        "--transducer", choices=CHOICES["transducer"], help="transducer model (default peano)"
    )
    p.add_argument(
        "--load-g",
        dest="load_g",
        type=_args.non_negative,
        help="load on the actuator, g (default 200)",
    )
    p.add_argument(
        "--capacitance",
        type=_args.positive,
        help="fixed capacitance for --transducer capacitor, F",
    )
    p.add_argument("--hv", choices=CHOICES["hv"], help="HV waveform (default sine)")
    p.add_argument(
        "--hv-offset",
        dest="hv_offset",
        type=_args.finite,
        help="HV offset (or DC level, ramp end), V",
    )
    p.add_argument("--hv-amplitude", dest="hv_amplitude", type=_args.finite, help="HV amplitude, V")
    p.add_argument(
        "--hv-frequency", dest="hv_frequency", type=_args.positive, help="HV frequency, Hz"
    )
    p.add_argument(
        "--duration",
        type=_args.positive,
        help="seconds to simulate (default 4); refused when the recording would not fit "
        "on the output's disk",
    )
    p.add_argument(
        "--no-noise",
        dest="noise",
        action="store_false",
        default=None,
        help="switch the noise sources off",
    )
    p.add_argument("--seed", type=_args.seed, help="noise seed (an integer >= 0)")
    p.add_argument(
        "--plot", help="write a figure of the first 20 ms of both channels and of Ca(t) to this PNG"
    )


def _scenario(args) -> tuple[dict, dict[str, str]]:
    """The scenario (defaults, then the TOML file, then the flags), each key checked, and
    where each value came from (a flag or ``FILE: key``, for messages)."""
    sc: dict[str, Any] = dict(DEFAULTS)
    origin = {k: f"{k} (default)" for k in DEFAULTS}
    if args.scenario:
        import tomllib

        with open(args.scenario, "rb") as f:
            try:
                extra = tomllib.load(f)
            except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
                raise ValueError(f"scenario {args.scenario}: not valid TOML: {e}") from None
        unknown = set(extra) - set(DEFAULTS)
        if unknown:
            raise ValueError(
                f"scenario {args.scenario}: unknown keys {sorted(unknown)}; known: {sorted(DEFAULTS)}"
            )
        sc.update(extra)
        origin.update({k: f"scenario {args.scenario}: {k}" for k in extra})
    for k in DEFAULTS:
        v = getattr(args, k, None)
        if v is not None:
            sc[k] = v
            origin[k] = "--no-noise" if k == "noise" else f"--{k.replace('_', '-')}"
    for k, allowed in CHOICES.items():
        if sc[k] not in allowed:
            raise ValueError(
                f"{origin[k]} = {sc[k]!r}: expected one of {', '.join(map(repr, allowed))}"
            )
    for k, limits in NUMBERS.items():
        check_number(sc[k], origin[k], **limits)
        if not limits.get("integer"):
            sc[k] = float(sc[k])
    if not isinstance(sc["noise"], bool):
        raise ValueError(f"{origin['noise']} = {sc['noise']!r}: expected true or false")
    if not isinstance(sc["board"], str) or not sc["board"]:
        raise ValueError(
            f"{origin['board']} = {sc['board']!r}: expected a preset name or a board file"
        )
    return sc, origin


def _hv(sc):
    from selfsense.sim import waveforms as w

    off, amp, f = float(sc["hv_offset"]), float(sc["hv_amplitude"]), float(sc["hv_frequency"])
    if sc["hv"] == "dc":
        return w.dc(off)
    if sc["hv"] == "sine":
        return w.sine(amp, f, offset=off)
    if sc["hv"] == "ramp":
        return w.ramp(0.0, off, 0.0, float(sc["duration"]))
    if sc["hv"] == "trapezoid":
        period = 1.0 / f
        return w.trapezoid(0.0, off, period, 0.2 * period, 0.3 * period, 0.2 * period)
    raise ValueError(f"hv must be dc, sine, trapezoid or ramp, got {sc['hv']!r}")


def _transducer(sc):
    import selfsense.transducers as td

    kind = sc["transducer"]
    models = {
        "peano": td.PeanoHasel,
        "folded": td.FoldedHasel,
        "dea": td.CircularDea,
        "arm": td.HaselArm,
    }
    if kind == "capacitor":
        return None
    if kind not in models:
        raise ValueError(
            f"transducer must be one of {sorted(models) + ['capacitor']}, got {kind!r}"
        )
    return models[kind]()


def run(args: argparse.Namespace) -> int:
    from selfsense._files import check_disk, check_memory, size_text
    from selfsense.board import as_json, resolve
    from selfsense.io import RecordingWriter
    from selfsense.sim import presets, stream
    from selfsense.transducers import weight

    check_output(args.output, "-o", (".npz", ".csv"))
    check_output(args.plot, "--plot", FIGURE_SUFFIXES)
    sc, origin = _scenario(args)
    try:
        board = resolve(sc["board"])  # a preset name or a board file
    except (ValueError, KeyError) as e:
        raise type(e)(f"{origin['board']} = {sc['board']!r}: {e}") from None
    supply = {"ideal": presets.IdealSupply(), "trek": presets.trek(), "emco": presets.emco()}[
        sc["supply"]
    ]
    noise = (
        (
            presets.trek_noise(seed=sc["seed"])
            if sc["supply"] == "trek"
            else presets.board_noise(seed=sc["seed"], board=board)
        )
        if sc["noise"]
        else None
    )
    cfg = presets.seed_board(board=board, supply=supply, noise=noise)
    fs = float(cfg.fs)
    f = float(cfg.board.f)
    duration = float(sc["duration"])
    ext = Path(args.output).suffix.lower()
    what = f"{origin['duration']} = {duration:g} s ({duration * fs:.6g} samples at {fs:g} Hz)"
    n_samples = duration * fs
    if n_samples < 0.5:
        raise ValueError(f"{what}: shorter than one sample")
    check_disk(args.output, n_samples * BYTES_PER_SAMPLE.get(ext, 48), f"{what} as {ext}")
    n = int(round(n_samples))
    model = _transducer(sc)
    if model is not None:
        # the mechanics run whole at 1 kHz: about 10 float64 arrays of its steps
        check_memory((duration * 1e3 + 3) * 80, f"{what}: stepping the transducer's mechanics")
    hv = _hv(sc)
    gain = {"trek": 5000.0, "emco": 1600.0}.get(sc["supply"], 1.0)
    ca_of_t: float | Callable[[np.ndarray], np.ndarray]
    if model is None:
        ca_of_t = float(sc["capacitance"])
        ca_grid = None
    else:
        t_mech = np.arange(0.0, duration + 2e-3, 1e-3)
        drive = f"{origin['transducer']} = {sc['transducer']!r} under the HV drive ({sc['hv']})"
        try:
            with np.errstate(all="ignore"):
                resp = model.simulate(t_mech, hv(t_mech), weight(float(sc["load_g"]) / 1000.0))
        except (ValueError, ArithmeticError) as e:
            raise ValueError(f"{drive}: the mechanics failed: {e}") from None
        ca_grid = (t_mech, np.asarray(resp.capacitance, float))
        bad = ~(np.isfinite(ca_grid[1]) & (ca_grid[1] > 0))
        if bad.any():
            k = int(np.argmax(bad))
            raise ValueError(
                f"{drive}: Ca(t = {t_mech[k]:g} s) = {ca_grid[1][k]!r}; check the HV levels "
                "and load_g"
            )
        ca_of_t = lambda t: np.interp(t, *ca_grid)  # noqa: E731
    command = lambda t: hv(t) / gain  # noqa: E731
    meta = {
        "fs": fs,
        "f": f,
        "scenario": sc,
        "board": as_json(cfg.board),
        "channels": ["vnet", "vm"],
    }
    bits = max(cfg.board.vm.adc.bits, cfg.board.vnet.adc.bits)
    code_type = np.int32 if bits <= 31 else np.int64  # never wrap a 32-bit code
    spec = {"codes": (code_type, (2,), "code"), "ca_true": ("float64", (), "F")}
    first = None
    w = RecordingWriter(args.output, spec, meta=meta)
    try:
        with w, progress(args) as prog:
            task = prog.add_task(f"simulating {size_text(n * 16)} of samples", total=n)
            for b in stream(cfg, n, ca=ca_of_t, command=command, block=1 << 16):
                codes = np.asarray(b.codes).astype(code_type)  # columns (Vnet, Vm)
                ca = np.broadcast_to(
                    np.asarray(ca_of_t(b.t) if callable(ca_of_t) else ca_of_t, float),
                    (len(b.t),),
                )
                w.write({"codes": codes, "ca_true": ca})
                if first is None:
                    first = (np.asarray(b.t), codes)
                prog.update(task, advance=len(b.t))
            if args.plot:  # before the recording is committed: a failure leaves -o as it was
                _plot(first, ca_grid, fs, args.plot)
    except KeyboardInterrupt as e:
        kept = (
            f"; the {w.rows} rows so far are in {w.partial} (marked incomplete)"
            if w.partial.exists() and w.partial != Path(args.output)
            else ""
        )
        raise type(e)(
            f"{str(e) or 'interrupted'} after {w.rows} of {n} samples: {args.output} not written (an "
            f"existing file is left as it was){kept}"
        ) from None
    rows = [
        ["samples", f"{n} x 2 channels at {fs:g} Hz"],
        ["sensing tone", f"{f:g} Hz"],
        [
            "Ca range",
            f"{np.min(ca_grid[1]) * 1e12:.1f} - {np.max(ca_grid[1]) * 1e12:.1f} pF"
            if ca_grid
            else f"{float(sc['capacitance']) * 1e12:.1f} pF",
        ],
        ["output", args.output],
    ]
    emit(
        args,
        table(["quantity", "value"], rows),
        {"samples": n, "fs": fs, "f": f, "output": args.output},
    )
    return 0


def _plot(first, ca_grid, fs, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, codes = first
    m = min(len(t), int(0.02 * fs))
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 5))
    a.plot(t[:m] * 1e3, codes[:m, 0], lw=1, label="Vnet channel")
    a.plot(t[:m] * 1e3, codes[:m, 1], lw=1, label="Vm channel")
    a.set_xlabel("time (ms)")
    a.set_ylabel("ADC code")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    if ca_grid is not None:
        b.plot(ca_grid[0], ca_grid[1] * 1e12, lw=1)
    b.set_xlabel("time (s)")
    b.set_ylabel("Ca (pF)")
    b.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
