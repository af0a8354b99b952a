"""Stream a synthetic two-channel sensing signal (int16 ADC codes) through the fused
pipeline at the upgrade's rates (1 MHz, 10 kHz sine, 1 kHz updates) and print the
detector's amplitudes and phases, the capacitance it recovers and the throughput."""
from __future__ import annotations

import argparse
import time

import numpy as np

from selfsense.cli._output import emit, table

HELP = "run the built-in demonstration (no hardware needed)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fs", type=float, default=1e6, help="ADC sample rate, Hz (default 1e6)")
    p.add_argument("--f", type=float, default=10e3, help="sensing frequency, Hz (default 1e4)")
    p.add_argument("--window-length", type=int, default=1000, help="window, samples (default 1000)")
    p.add_argument("--chunk", type=int, default=1000, help="samples per process() call (default 1000)")
    p.add_argument("--duration", type=float, default=2.0, help="stream length, s (default 2)")


def run(args: argparse.Namespace) -> int:
    from selfsense import Circuit, PhaseDetector, Supply, forward
    from selfsense.pipeline import build_pipeline, records

    fs, f, nw = args.fs, args.f, args.window_length
    circuit, supply = Circuit.authors_board(), Supply.authors_firmware()
    windows = int(args.duration * fs) // nw
    t_win = np.arange(windows) * nw / fs
    ca_true = 200e-12 * (1 + 0.5 * np.sin(2 * np.pi * 1.0 * t_win))  # a 1 Hz actuation
    vm = forward(ca_true, circuit, supply, f, 12.0).vm
    n = np.arange(windows * nw)
    e = np.exp(2j * np.pi * f * n / fs)
    rng = np.random.default_rng(0)
    lsb = 24.0 / 65536  # a 16-bit ADC spanning +-12 V
    x = np.stack([12.0 * e.real, (np.repeat(vm, nw) * e).real], axis=1) + rng.normal(0, 2 * lsb, (len(n), 2))
    codes = np.clip(np.round(x / lsb), -32768, 32767).astype(np.int16)

    det = PhaseDetector(f, fs, nw, channels=2)
    ph = det.process(codes) * lsb
    pipe = build_pipeline(f, fs, nw, circuit=circuit, supply=supply)
    t0 = time.perf_counter()
    recs = [pipe.process(codes[i : i + args.chunk]) for i in range(0, len(codes), args.chunk)]
    dt = time.perf_counter() - t0
    ca = records(np.concatenate(recs))["ca"]
    err = np.abs(ca / ca_true - 1)
    amp, phase = np.abs(ph).mean(axis=0), np.angle(ph[0])
    rows = [
        ["Vnet amplitude", f"{amp[0]:.4f} V"],
        ["Vm amplitude (mean)", f"{amp[1]:.4f} V"],
        ["Vm phase re Vnet, window 0", f"{phase[1] - phase[0]:+.4f} rad"],
        ["Ca range recovered", f"{ca.min() * 1e12:.1f} - {ca.max() * 1e12:.1f} pF"],
        ["Ca error (median / max)", f"{np.median(err) * 100:.3f} % / {err.max() * 100:.3f} %"],
        ["throughput", f"{len(codes) / dt / 1e6:.0f} M sample-pairs/s ({args.chunk}-sample chunks)"],
    ]
    text = (
        f"synthetic stream: {len(codes)} samples x 2 channels (int16) at fs = {fs:g} Hz, "
        f"f = {f:g} Hz, N = {nw}, {windows} windows\n" + table(["quantity", "value"], rows)
    )
    emit(args, text, {r[0]: r[1] for r in rows})
    return 0
