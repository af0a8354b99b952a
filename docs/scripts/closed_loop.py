"""Reproduce the seed's Fig. 7d closed-loop experiment in simulation, and the 1 kHz upgrade.

Writes ``docs/figures/closed_loop_fig7d.png``, ``docs/figures/closed_loop_upgrade.png`` and
prints the tables of ``docs/closed-loop.md``.

Usage: ``python docs/scripts/closed_loop.py``  (about a minute)
"""

from __future__ import annotations

import time
from pathlib import Path

from selfsense._markdown import table as markdown
from selfsense.control import ClosedLoop, LoopConfig, steps
from selfsense.control.experiment import (
    PAPER,
    STEP_HEADER,
    plot_fig7d,
    plot_run,
    run_fig7d,
    step_metrics,
    step_rows,
)

FIG = Path(__file__).resolve().parents[1] / "figures"


def main() -> None:
    FIG.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    mono = run_fig7d(calibration_form="monotone")
    poly = run_fig7d(calibration_form="poly2")
    plot_fig7d(mono, str(FIG / "closed_loop_fig7d.png"))
    loop_time = mono.steps.wall_time + mono.ramp.wall_time + mono.sine.wall_time
    print(
        f"Fig. 7d sequence: {len(mono.steps.t) + len(mono.ramp.t) + len(mono.sine.t)} loop periods "
        f"({(mono.steps.t[-1] + mono.ramp.t[-1] + mono.sine.t[-1]):.0f} s of plant time) simulated in "
        f"{loop_time:.1f} s; whole script so far {time.perf_counter() - t0:.1f} s\n"
    )
    print(
        "| metric | selfsense, monotone calibration | selfsense, 2nd-order calibration | seed paper |"
    )
    print("|---|---:|---:|---:|")
    for k, p in PAPER.items():
        print(f"| {k} | {mono.metrics[k]:.2f} | {poly.metrics[k]:.2f} | {p:.2f} |")
    print("\nevery step, monotone calibration:\n")
    print(markdown(STEP_HEADER, step_rows(mono.step_table)))

    rows = []
    # the rate comparison on the quasi-static plant (see docs/closed-loop.md for why)
    import dataclasses

    for name, cfg in [
        ("seed: 40 kHz ADC, 1 kHz sine, 90 Hz loop", LoopConfig(plant="quasi-static")),
        (
            "upgrade: 1 MHz ADC, 10 kHz sine, 1 kHz loop",
            dataclasses.replace(LoopConfig.upgrade(), plant="quasi-static"),
        ),
    ]:
        loop = ClosedLoop(cfg)
        loop.calibrate(form="monotone")
        gains = loop.relay_tune()
        for label, g in [
            ("seed gains", None),
            ("relay-tuned", {k: gains[k] for k in ("kp", "ki", "kd")}),
        ]:
            if g:
                loop.config.gains = g
            r = loop.run(lambda t: steps(t), duration=25.0)
            m, _ = step_metrics(r)
            rows.append((name, label, loop.config.gains, m))
            if cfg.fs > 1e5 and g:
                plot_run(
                    r,
                    str(FIG / "closed_loop_upgrade.png"),
                    title="1 kHz loop, relay-tuned gains: steps",
                )
        print(f"\nrelay test ({name}): Ku = {gains['ku']:.3g} V/m, Tu = {gains['tu'] * 1e3:.1f} ms")
    print(
        "\n| configuration | gains | kp (V/m) | ki (V/(m s)) | kd (V s/m) | rise 4→16 | rise 16→24 | fall 24→16 | fall 16→4 | sse 16 / 24 mm |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, label, g, m in rows:
        print(
            f"| {name} | {label} | {g['kp']:.3g} | {g['ki']:.3g} | {g['kd']:.3g} | "
            f"{m['rise 4→16 mm (ms)']:.0f} ms | {m['rise 16→24 mm (ms)']:.0f} ms | {m['fall 24→16 mm (ms)']:.0f} ms | "
            f"{m['fall 16→4 mm (ms)']:.0f} ms | {m['steady-state error 16 mm (%)']:.2f} / {m['steady-state error 24 mm (%)']:.2f} % |"
        )
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
