"""PID from Python: selfsense.Pid against simple-pid (the most used Python PID), same run.

Measures (1) one streaming step per call, (2) block mode (``Pid.run``) per step, and checks
that both controllers compute the same command on the same inputs (plain PID, fixed dt,
output limits, no derivative filter: the configuration the two have in common).

Usage: ``python benches/bench_pid.py [--steps N] [--json FILE]``
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
from selfsense import Pid


def best_of(fn, repeat: int = 7) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200_000, help="steps per timing (default 200000)")
    ap.add_argument("--json", help="write the results to this file")
    args = ap.parse_args()
    import simple_pid

    n = args.steps
    dt = 1 / 90
    y = np.sin(np.arange(n) * 1e-3) * 0.1 + 0.5
    ylist = y.tolist()
    kp, ki, kd = 0.045, 0.9, 0.001

    # correctness: same commands (simple-pid: derivative on measurement, integral limited
    # to the output limits; ours with int limits = output limits behaves the same here)
    sp = simple_pid.PID(kp, ki, kd, setpoint=0.6, sample_time=None, output_limits=(0.0, 1.2))
    ours = Pid(
        kp, ki, kd, dt, out_min=0.0, out_max=1.2, int_min=0.0, int_max=1.2, anti_windup="none"
    )
    a = [sp(v, dt=dt) for v in ylist[:2000]]
    b = [ours.step(0.6, v) for v in ylist[:2000]]
    max_diff = float(np.max(np.abs(np.array(a) - np.array(b))))

    def run_simple():
        p = simple_pid.PID(kp, ki, kd, setpoint=0.6, sample_time=None, output_limits=(0.0, 1.2))
        for v in ylist:
            p(v, dt=dt)

    def run_stream():
        p = Pid(kp, ki, kd, dt, out_min=0.0, out_max=1.2)
        step = p.step
        for v in ylist:
            step(0.6, v)

    def run_block():
        Pid(kp, ki, kd, dt, out_min=0.0, out_max=1.2).run(0.6, y)

    def run_block_u():
        Pid(kp, ki, kd, dt, out_min=0.0, out_max=1.2).run(0.6, y, terms=False)

    buf = np.empty(n)

    def run_block_out():
        Pid(kp, ki, kd, dt, out_min=0.0, out_max=1.2).run(0.6, y, terms=False, out=buf)

    t_simple = best_of(run_simple, 5) / n
    t_stream = best_of(run_stream, 5) / n
    t_block = best_of(run_block, 9) / n
    t_block_u = best_of(run_block_u, 9) / n
    t_block_out = best_of(run_block_out, 9) / n
    rows = [
        ("simple-pid 2.0.1, one call per step", t_simple, 1.0),
        ("selfsense Pid.step, one call per step", t_stream, t_simple / t_stream),
        (f"selfsense Pid.run, block of {n} steps, all terms", t_block, t_simple / t_block),
        (f"selfsense Pid.run(terms=False), block of {n} steps", t_block_u, t_simple / t_block_u),
        (
            f"selfsense Pid.run(terms=False, out=buffer), block of {n} steps",
            t_block_out,
            t_simple / t_block_out,
        ),
    ]
    print(
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}"
    )
    print(f"commands agree with simple-pid to {max_diff:.2e} (2000 steps)\n")
    print("| controller | ns/step | speed-up vs simple-pid |")
    print("|---|---:|---:|")
    for name, t, s in rows:
        print(f"| {name} | {t * 1e9:.1f} | {s:.1f}x |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {
                    "max_diff": max_diff,
                    "rows": [dict(name=r[0], ns_per_step=r[1] * 1e9, speedup=r[2]) for r in rows],
                },
                f,
                indent=2,
            )


if __name__ == "__main__":
    main()
