"""Closed-loop run of the simulated HASEL arm through self-sensing on a chosen reference:
the seed's steps, ramp or sine, or an arbitrary waveform from a CSV (t in s, reference in
m); prints every step's metrics (and the ramp's or the sine's) and, with ``--plot``, a figure. The set-up is ``--board`` (a preset or a board
file; default the seed board): the plant's sensing (the circuit simulator or the
quasi-static source) and the loop's pipeline both use it."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import numpy as np

from selfsense.board import describe, preset_name
from selfsense.cli import _args
from selfsense.cli._args import add_board, loop_config
from selfsense.cli._output import FIGURE_SUFFIXES, check_output, emit, table

HELP = "closed-loop run with a reference waveform -> metrics and plot"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--reference",
        default="steps",
        help="'steps', 'ramp', 'sine' or a CSV file of (t, reference in m)",
    )
    p.add_argument(
        "--duration", type=_args.positive, help="s (default: the reference's own length)"
    )
    add_board(
        p,
        upgrade="the upgrade's loop: 1 kHz on 1000-sample rect windows, 50 Hz filter, "
        "quasi-static plant, on --board (default: the upgrade board, 1 MHz ADC, 10 kHz sine)",
    )
    p.add_argument(
        "--plant",
        choices=["circuit", "quasi-static"],
        help="circuit simulator or quasi-static sensing (default circuit; quasi-static "
        "with --upgrade)",
    )
    p.add_argument(
        "--calibration-duration",
        type=_args.positive,
        default=40.0,
        help="length of the open-loop characterisation run, s (default 40)",
    )
    p.add_argument("--tune", action="store_true", help="relay auto-tune the gains first")
    p.add_argument(
        "--calibration", default="monotone", help="calibration form fitted first (default monotone)"
    )
    p.add_argument(
        "--plot", metavar="PNG", help="write a figure of the run (reference, true and sensed)"
    )


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from selfsense.control import ClosedLoop, sine, steps
    from selfsense.control.experiment import (
        PAPER_HEADER,
        STEP_HEADER,
        paper_comparison,
        paper_rows,
        ramp_metrics,
        sine_metrics,
        step_metrics,
        step_rows,
        step_table,
        triangle,
    )
    from selfsense.control.metrics import tracking_error

    check_output(args.plot, "--plot", FIGURE_SUFFIXES)
    builtin: dict[str, tuple[Callable[[np.ndarray], np.ndarray], float]] = {
        "steps": (steps, 25.0),
        "ramp": (triangle, 19.3),
        "sine": (sine, 9.0),
    }
    table_ref = None if args.reference in builtin else _reference_csv(args.reference)
    cfg = loop_config(args, **({"plant": args.plant} if args.plant else {}))
    loop = ClosedLoop(cfg)
    with Console(stderr=True, quiet=args.quiet).status(
        "calibrating (open-loop characterisation) ..."
    ):
        loop.calibrate(duration=args.calibration_duration, form=args.calibration)
    if args.tune:
        with Console(stderr=True, quiet=args.quiet).status("relay auto-tuning ..."):
            g = loop.relay_tune()
        loop.config.gains = {k: g[k] for k in ("kp", "ki", "kd")}
    if table_ref is None:
        ref, dur = builtin[args.reference]
        dur = args.duration or dur
        res = loop.run(ref, duration=dur)
    else:
        t_ref, r_ref = table_ref
        dur = args.duration or float(t_ref[-1])
        res = loop.run(lambda t: np.interp(t, t_ref, r_ref), duration=dur)
    err = res.displacement - res.reference
    preset = preset_name(cfg.board)
    rows = [
        ["board", preset or "(custom)"],
        ["loop", f"{cfg.fs / cfg.hop:.0f} Hz ({cfg.plant} plant)"],
        [
            "gains kp / ki / kd",
            " / ".join(f"{loop.config.gains[k]:.3g}" for k in ("kp", "ki", "kd")),
        ],
        [
            "RMS tracking error",
            f"{np.sqrt(np.mean(err**2)) * 1e3:.3f} mm ({tracking_error(res.displacement, res.reference):.2f} % of range)",
        ],
        ["simulated", f"{dur:.1f} s in {res.wall_time:.2f} s"],
    ]
    data: dict[str, Any] = {
        "board": describe(cfg.board),
        "loop_rate_hz": cfg.fs / cfg.hop,
        "plant": cfg.plant,
        "rms_error_m": float(np.sqrt(np.mean(err**2))),
        "wall_time_s": res.wall_time,
    }
    text = table(["quantity", "value"], rows)
    if args.reference == "steps":
        infos = step_table(res)
        m, why = step_metrics(res)
        text += "\n\nevery step (true displacement):\n\n" + table(STEP_HEADER, step_rows(infos))
        text += "\n\nbeside the seed paper:\n\n" + table(PAPER_HEADER, paper_rows(m, why))
        data["steps"] = [i.as_dict() for i in infos]
        data["metrics"] = m
        data["reasons"] = why
        data["paper_comparison"] = [r for r in paper_comparison(m) if r["metric"] in m]
    if args.reference == "ramp":
        rm = ramp_metrics(res)
        text += "\n\n" + table(["ramp", "value"], [[k, f"{v:.4g}"] for k, v in rm.items()])
        data["ramp"] = rm
    if args.reference == "sine":
        sm = sine_metrics(res)
        text += "\n\n" + table(["sine", "value"], [[k, f"{v:.4g}"] for k, v in sm.items()])
        data["sine"] = sm
    if args.plot:
        from selfsense._files import replacing
        from selfsense.control.experiment import plot_run

        with replacing(args.plot) as tmp:
            plot_run(res, str(tmp), title=f"closed loop: {args.reference}")
        text += f"\n\nfigure: {args.plot}"
    emit(args, text, data)
    return 0


def _reference_csv(path: str) -> tuple[np.ndarray, np.ndarray]:
    """A reference waveform file: rows of (t in s, reference in m), t increasing from >= 0,
    all finite; a bad row is named."""
    rows: list[tuple[float, float]] = []
    with open(path, encoding="utf-8") as fh:
        for no, line in enumerate(fh, start=1):
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            fields = [v.strip() for v in text.split(",")]
            if len(fields) != 2:
                raise ValueError(
                    f"--reference {path}: line {no} has {len(fields)} fields; expected t, reference"
                )
            try:
                t, r = float(fields[0]), float(fields[1])
            except ValueError:
                raise ValueError(
                    f"--reference {path}: line {no}: {text!r} is not two numbers"
                ) from None
            if not (np.isfinite(t) and np.isfinite(r)):
                raise ValueError(f"--reference {path}: line {no}: {text!r} is not finite")
            if t < 0 or (rows and t <= rows[-1][0]):
                raise ValueError(
                    f"--reference {path}: line {no}: t = {t:g} s; times must increase from >= 0"
                )
            rows.append((t, r))
    if len(rows) < 2:
        raise ValueError(
            f"--reference {path}: needs at least 2 rows of (t, reference), got {len(rows)}"
        )
    a = np.asarray(rows)
    return a[:, 0], a[:, 1]
