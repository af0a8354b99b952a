"""Benchmark of the simulator from Python.

Full circuit of seed Fig. 1d at fs = 1 MHz: 12 V / 10 kHz generator, seed network with the
Zener clamp, Trek 50/12-like supply driven by a 0.5 Hz sine command (3 kV ± 1 kV), Ca(t)
(200 pF ± 50 % at 5 Hz) and Rp(t) given per sample, both chains (100 kHz low-pass, 16-bit
ADC), no recording; ``stream`` in 100 000-sample blocks (Ca, Rp and the command evaluated
in numpy per block, included in the time). Target: >= 20 M simulated samples/s (20x real
time at 1 MHz) on one core.

Also checks correctness inside the benchmark: the Vm phasor of a steady run equals the
exact AC solution to the accuracy of the substep count.

Run: ``python benches/bench_sim.py [--seconds 2] [--substeps 1 2] [--integrated 1 3] [--noise]``
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from selfsense import demodulate, sim


def config(substeps: int, noise: bool, exact: bool = True) -> sim.SimulationConfig:
    cfg = sim.upgrade_board(supply=sim.trek(), substeps=substeps)
    cfg.exact_tones = exact
    if noise:
        cfg.noise = sim.trek_noise(seed=1)
    return cfg


def run(cfg: sim.SimulationConfig, seconds: float, block: int) -> float:
    n = int(seconds * cfg.fs)

    def ca(t):
        return 200e-12 * (1 + 0.5 * np.sin(2 * np.pi * 5 * t))

    def rp(t):
        return 1e10 * (1 + 0.1 * np.sin(2 * np.pi * 0.3 * t))

    cmd = sim.waveforms.sine(0.2, 0.5, offset=0.6)
    t0 = time.perf_counter()
    total = 0
    for b in sim.stream(cfg, n, ca=ca, rp=rp, command=cmd, block=block):
        total += b.codes.shape[0]
    dt = time.perf_counter() - t0
    return total / dt


def kernel_only(cfg: sim.SimulationConfig, seconds: float, block: int) -> float:
    """Same, with the per-block inputs precomputed (the core kernel plus the binding)."""
    s = sim.Simulator(cfg.to_dict())
    s.settle(0.6, 200e-12, 1e10)
    t = np.arange(block) / cfg.fs
    ca = 200e-12 * (1 + 0.5 * np.sin(2 * np.pi * 5 * t))
    rp = 1e10 * np.ones(block)
    cmd = 0.6 + 0.2 * np.sin(2 * np.pi * 0.5 * t)
    reps = max(1, int(seconds * cfg.fs / block))
    t0 = time.perf_counter()
    for _ in range(reps):
        s.process(block, cmd, ca, rp)
    return reps * block / (time.perf_counter() - t0)


def accuracy(substeps: int, exact: bool = True) -> float:
    cfg = sim.upgrade_board(substeps=substeps)
    cfg.exact_tones = exact
    r = sim.simulate(cfg, 2e-3, ca=200e-12, record=True)
    x = demodulate(r.internals["vm"], 10e3, 1e6, 2000)[0, 0]
    want = sim.ac_solution(cfg.board, 10e3, 200e-12, vnet=12.0)["vm"]
    return abs(x / want - 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per case")
    ap.add_argument(
        "--substeps",
        type=int,
        nargs="+",
        default=[1, 2],
        help="substep counts run with exact tones (the default formulation)",
    )
    ap.add_argument(
        "--integrated",
        type=int,
        nargs="*",
        default=[1, 3],
        help="substep counts run with the tones integrated (exact_tones=False; 3 was "
        "the accuracy default of that formulation at 1 MHz)",
    )
    ap.add_argument("--block", type=int, default=100_000)
    ap.add_argument(
        "--noise",
        action="store_true",
        help="also run with the trek_noise preset (ADC, amplifier, ripple, 0-2 kHz supply noise)",
    )
    a = ap.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}"
    )
    print(
        f"{'substeps':>8} {'tones':>10} {'noise':>6} {'stream M/s':>11} {'kernel M/s':>11} {'x real time':>12} {'|dVm|/|Vm|':>11}"
    )
    cases = [(m, True) for m in a.substeps] + [(m, False) for m in a.integrated]
    for m, exact in cases:
        for noise in [False, True] if a.noise else [False]:
            cfg = config(m, noise, exact)
            full = run(cfg, a.seconds, a.block)
            k = kernel_only(cfg, a.seconds, a.block)
            mode = "exact" if exact else "integrated"
            print(
                f"{m:>8} {mode:>10} {str(noise):>6} {full / 1e6:>11.2f} {k / 1e6:>11.2f} {full / cfg.fs:>12.1f} "
                f"{accuracy(m, exact):>11.1e}"
            )


if __name__ == "__main__":
    main()
