"""Measure this machine's throughput for the detector, the PID and the fused pipeline
(quick versions of the scripts in ``benches/``)."""

from __future__ import annotations

import argparse
import time

import numpy as np

from selfsense.cli import _args
from selfsense.cli._output import emit, progress, table

HELP = "print the throughput table on this machine"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--seconds",
        type=_args.positive,
        default=0.5,
        help="minimum time per measurement, s (default 0.5)",
    )


def _rate(fn, items: float, seconds: float) -> float:
    fn()
    best, spent = float("inf"), 0.0
    while spent < seconds:
        t0 = time.perf_counter()
        fn()
        d = time.perf_counter() - t0
        best, spent = min(best, d), spent + d
    return items / best


def run(args: argparse.Namespace) -> int:
    from selfsense._core import PhaseDetector, Pid
    from selfsense.circuit import Circuit, Supply
    from selfsense.pipeline import build_pipeline

    rng = np.random.default_rng(0)
    big = rng.integers(-2000, 2000, size=(4_000_000, 2)).astype(np.int16)
    chunk = big[:1000].copy()
    det = PhaseDetector(1e4, 1e6, 1000)
    pipe = build_pipeline(
        1e4,
        1e6,
        1000,
        circuit=Circuit.authors_board(),
        supply=Supply.authors_firmware(),
        filter_cutoff=5.0,
        pid=dict(kp=1.0, ki=1.0, kd=0.0),
    )
    pid = Pid(0.045, 0.9, 0.001, 1e-3)
    y = rng.normal(size=100_000)
    s = args.seconds
    cases = [
        (
            "PhaseDetector, int16, 2 ch, N = 1000",
            lambda: det.process(big),
            len(big),
            1e-6,
            "M sample-pairs/s",
            ".0f",
        ),
        (
            "PhaseDetector.process, 1000-sample chunk",
            lambda: det.process(chunk),
            1,
            -1e6,
            "µs/call",
            ".2f",
        ),
        (
            "Pipeline, int16, 1 kHz updates",
            lambda: pipe.process(big),
            len(big),
            1e-6,
            "M sample-pairs/s",
            ".0f",
        ),
        (
            "Pipeline.process, 1000-sample chunk",
            lambda: pipe.process(chunk),
            1,
            -1e6,
            "µs/call",
            ".2f",
        ),
        ("Pid.run (block)", lambda: pid.run(0.5, y), len(y), -1e9, "ns/step", ".1f"),
        (
            "Pid.step from Python",
            lambda: [pid.step(0.5, v) for v in y[:10000]],
            10000,
            -1e9,
            "ns/step",
            ".0f",
        ),
    ]
    rows = []
    with progress(args) as prog:
        for name, fn, items, scale, unit, fmt in prog.track(cases, description="measuring"):
            rate = _rate(fn, items, s)
            value = rate * scale if scale > 0 else -scale / rate
            rows.append([name, f"{value:{fmt}} {unit}"])
    emit(args, table(["kernel", "measured"], rows), {r[0]: r[1] for r in rows})
    return 0
