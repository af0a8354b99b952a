"""The ``selfsense`` command line."""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def _demo(args: argparse.Namespace) -> int:
    from selfsense import PhaseDetector

    fs, f, n_win = args.fs, args.f, args.window_length
    n = int(args.duration * fs)
    t = np.arange(n) / fs
    rng = np.random.default_rng(0)
    vnet = 12.0 * np.cos(2 * np.pi * f * t)
    vm = 0.95 * np.cos(2 * np.pi * f * t + 0.6) + 1e-3 * rng.standard_normal(n)
    codes = np.stack([vnet, vm], axis=1) / 24.0 * 4096
    codes = np.clip(np.round(codes), -32768, 32767).astype(np.int16)
    det = PhaseDetector(f, fs, n_win, channels=2)
    t0 = time.perf_counter()
    out = np.concatenate([det.process(codes[i : i + args.chunk]) for i in range(0, n, args.chunk)])
    dt = time.perf_counter() - t0
    amp = np.abs(out).mean(axis=0) * 24.0 / 4096
    ph = np.angle(out).mean(axis=0)
    if not args.quiet:
        print(f"synthetic stream: {n} samples x 2 channels (int16) at fs = {fs:g} Hz, f = {f:g} Hz, N = {n_win}")
        print(f"windows: {out.shape[0]}")
        print(f"Vnet: amplitude {amp[0]:.6f} V, phase {ph[0]:+.6f} rad")
        print(f"Vm  : amplitude {amp[1]:.6f} V, phase {ph[1]:+.6f} rad")
        print(f"phase of Vm relative to Vnet: {np.angle(np.mean(out[:, 1] / out[:, 0])):+.6f} rad")
        print(f"throughput: {n / dt / 1e6:.1f} M sample-pairs/s in {args.chunk}-sample chunks")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``selfsense`` command."""
    p = argparse.ArgumentParser(prog="selfsense", description="Capacitive self-sensing of soft electrostatic actuators.")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="stream a synthetic two-channel signal through the detector")
    d.add_argument("--fs", type=float, default=1e6, help="sample rate, Hz (default 1e6)")
    d.add_argument("--f", type=float, default=10e3, help="sensing frequency, Hz (default 1e4)")
    d.add_argument("--window-length", type=int, default=1000, help="window length, samples (default 1000)")
    d.add_argument("--chunk", type=int, default=1000, help="samples per process() call (default 1000)")
    d.add_argument("--duration", type=float, default=2.0, help="stream length, s (default 2)")
    d.add_argument("--quiet", action="store_true", help="print nothing")
    d.set_defaults(func=_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``selfsense`` command; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (ValueError, TypeError) as e:
        print(f"selfsense: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
