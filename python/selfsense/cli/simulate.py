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

import numpy as np

from selfsense.cli._output import emit, table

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
    p.add_argument(
        "--supply", choices=["ideal", "trek", "emco"], help="HV supply model (default trek)"
    )
    p.add_argument(
        "--transducer",
        choices=["peano", "folded", "dea", "arm", "capacitor"],
        help="transducer model (default peano)",
    )
    p.add_argument(
        "--load-g", dest="load_g", type=float, help="load on the actuator, g (default 200)"
    )
    p.add_argument(
        "--capacitance", type=float, help="fixed capacitance for --transducer capacitor, F"
    )
    p.add_argument(
        "--hv", choices=["dc", "sine", "trapezoid", "ramp"], help="HV waveform (default sine)"
    )
    p.add_argument(
        "--hv-offset", dest="hv_offset", type=float, help="HV offset (or DC level, ramp end), V"
    )
    p.add_argument("--hv-amplitude", dest="hv_amplitude", type=float, help="HV amplitude, V")
    p.add_argument("--hv-frequency", dest="hv_frequency", type=float, help="HV frequency, Hz")
    p.add_argument("--duration", type=float, help="seconds to simulate (default 4)")
    p.add_argument(
        "--no-noise",
        dest="noise",
        action="store_false",
        default=None,
        help="switch the noise sources off",
    )
    p.add_argument("--seed", type=int, help="noise seed")
    p.add_argument(
        "--plot", help="write a figure of the first 20 ms of both channels and of Ca(t) to this PNG"
    )


def _scenario(args) -> dict:
    sc = dict(DEFAULTS)
    if args.scenario:
        import tomllib

        with open(args.scenario, "rb") as f:
            extra = tomllib.load(f)
        unknown = set(extra) - set(DEFAULTS)
        if unknown:
            raise ValueError(f"scenario: unknown keys {sorted(unknown)}; known: {sorted(DEFAULTS)}")
        sc.update(extra)
    for k in DEFAULTS:
        v = getattr(args, k, None)
        if v is not None:
            sc[k] = v
    return sc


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
    from selfsense.io import RecordingWriter
    from selfsense.sim import presets, stream
    from selfsense.transducers import weight

    sc = _scenario(args)
    from selfsense.board import as_json, resolve

    board = resolve(sc["board"])  # a preset name or a board file
    supply = {"ideal": presets.IdealSupply(), "trek": presets.trek(), "emco": presets.emco()}.get(
        sc["supply"]
    )
    if supply is None:
        raise ValueError(f"supply must be ideal, trek or emco, got {sc['supply']!r}")
    noise = (
        (
            presets.trek_noise(seed=int(sc["seed"]))
            if sc["supply"] == "trek"
            else presets.board_noise(seed=int(sc["seed"]), board=board)
        )
        if sc["noise"]
        else None
    )
    cfg = presets.seed_board(board=board, supply=supply, noise=noise)
    fs = float(cfg.fs)
    f = float(cfg.board.f)
    duration = float(sc["duration"])
    n = int(round(duration * fs))
    hv = _hv(sc)
    gain = {"trek": 5000.0, "emco": 1600.0}.get(sc["supply"], 1.0)
    model = _transducer(sc)
    ca_of_t: float | Callable[[np.ndarray], np.ndarray]
    if model is None:
        ca_of_t = float(sc["capacitance"])
        ca_grid = None
    else:
        t_mech = np.arange(0.0, duration + 2e-3, 1e-3)
        resp = model.simulate(t_mech, hv(t_mech), weight(float(sc["load_g"]) / 1000.0))
        ca_grid = (t_mech, np.asarray(resp.capacitance, float))
        ca_of_t = lambda t: np.interp(t, *ca_grid)  # noqa: E731
    command = lambda t: hv(t) / gain  # noqa: E731
    meta = {
        "fs": fs,
        "f": f,
        "scenario": sc,
        "board": as_json(cfg.board),
        "channels": ["vnet", "vm"],
    }
    spec = {"codes": ("int32", (2,), "code"), "ca_true": ("float64", (), "F")}
    from rich.progress import Progress

    blocks = 0
    first = None
    with (
        RecordingWriter(args.output, spec, meta=meta) as w,
        Progress(disable=args.quiet, transient=True) as prog,
    ):
        task = prog.add_task("simulating", total=n)
        for b in stream(cfg, n, ca=ca_of_t, command=command, block=1 << 16):
            codes = np.asarray(b.codes).astype(np.int32)  # columns (Vnet, Vm)
            ca = np.broadcast_to(
                np.asarray(ca_of_t(b.t) if callable(ca_of_t) else ca_of_t, float), (len(b.t),)
            )
            w.write({"codes": codes, "ca_true": ca})
            if first is None:
                first = (np.asarray(b.t), codes)
            prog.update(task, advance=len(b.t))
            blocks += 1
    if args.plot:
        _plot(first, ca_grid, fs, args.plot)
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
    fig.savefig(path, dpi=110)
    plt.close(fig)
