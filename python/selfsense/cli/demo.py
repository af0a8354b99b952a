"""The closed-loop demonstration on built-in defaults (no hardware needed): the seed's
two-Peano-HASEL arm lifting 20 g, driven by a Trek-like amplifier, with its displacement
self-sensed from the two ADC channels (detector → de-embedding → phasor solve →
calibration → 5 Hz low-pass → PID, all in the fused Rust pipeline) and controlled through
the seed's Fig. 7d references. Prints the metric table beside the paper's and writes the
figure. ``--board`` chooses the set-up (default the seed board) the plant and the pipeline
share."""

from __future__ import annotations

import argparse
import time

from selfsense.board import describe, preset_name
from selfsense.cli import _args
from selfsense.cli._args import add_board, loop_config
from selfsense.cli._output import FIGURE_SUFFIXES, check_output, emit, progress

HELP = "run the closed-loop actuator demonstration (no hardware needed)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--figure",
        default="selfsense-demo.png",
        help="where to write the figure (default selfsense-demo.png)",
    )
    add_board(
        p,
        upgrade="the upgrade's 1 kHz loop (quasi-static plant) on --board (default: the "
        "upgrade board, 1 MHz ADC, 10 kHz sine) instead",
    )
    p.add_argument(
        "--calibration",
        default="monotone",
        help="calibration form fitted first (default monotone; the seed used poly2)",
    )
    p.add_argument("--seed", type=_args.seed, default=0, help="noise seed (an integer >= 0)")


def run(args: argparse.Namespace) -> int:
    from selfsense._files import replacing
    from selfsense.control.experiment import plot_fig7d, run_fig7d

    check_output(args.figure, "--figure", FIGURE_SUFFIXES)
    cfg = loop_config(args)
    t0 = time.perf_counter()
    with progress(args) as prog:
        task = prog.add_task("calibration, steps, ramp, sine", total=4)
        res = run_fig7d(
            cfg,
            calibration_form=args.calibration,
            seed=args.seed,
            progress=lambda stage: prog.update(task, advance=1, description=f"{stage} done"),
        )
    wall = time.perf_counter() - t0
    if args.figure:
        with replacing(args.figure) as tmp:
            plot_fig7d(res, str(tmp))
    head = (
        f"closed loop through self-sensing: arm of two Peano-HASELs lifting 20 g, "
        f"board {preset_name(cfg.board) or '(custom)'}, {cfg.fs / 1e3:g} kHz ADC, {cfg.f / 1e3:g} kHz sensing sine, {cfg.fs / cfg.hop:.0f} Hz loop; "
        f"{res.steps.t[-1] + res.ramp.t[-1] + res.sine.t[-1]:.0f} s of plant time simulated in {wall:.1f} s\n"
    )
    tail = f"\nfigure: {args.figure}" if args.figure else ""
    emit(
        args,
        head + res.table() + tail,
        {"board": describe(cfg.board), **res.as_dict(), "wall_time_s": wall},
    )
    return 0
