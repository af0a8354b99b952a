#!/usr/bin/env python3
"""Drift soak of ``selfsense.PhaseDetector``: drift-free over long streams.

Feeds ``--samples`` samples per channel (default 1e9) of a stationary two-channel tone at
f/fs = 1/100 (fs = 1 MHz, f = 10 kHz; N = 1000 holds 10 whole cycles) through one
``PhaseDetector`` and checks that every window's phasor stays within ``--tol`` (default
1e-6) of the first window's: relative amplitude ``| |X_k| - |X_0| | / |X_0|``, phase
``|arg(X_k / X_0)|`` (radians, i.e. relative to one radian), and ``|X_k - X_0| / |X_0|``.

The tone is generated with exact integer phase reduction, ``x[s] = A cos(2π (s mod 100)/100 + φ)``;
one period-aligned block of 1 000 000 frames is computed once (stored twice over, so that a
chunk of any length up to the block starting at any offset is one contiguous view) and
reused, so generation costs nothing and memory stays small. Chunks are ``--chunk`` frames
long; with ``--jitter`` (default on) every 16th call is instead a random length in
[0, 4999], so windows straddle calls at arbitrary points.

Prints progress and a final verdict; exit status 0 for PASS, 1 for FAIL.

    python benches/soak_detector.py                       # the full 1e9-sample soak, iq + goertzel
    python benches/soak_detector.py --samples 1e8 --dtype float64 --hop 37
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

FS = 1_000_000
F = 10_000
PERIOD = FS // math.gcd(F, FS)  # 100 samples
BLOCK = 1_000_000  # a multiple of PERIOD
AMP = (12000.0, 9000.0)
PHI = (0.3, -1.1)


def import_selfsense(retries: int = 30, wait: float = 5.0):
    for i in range(retries):
        try:
            import selfsense

            selfsense.PhaseDetector(F, FS, 1000)
            return selfsense
        except Exception as e:  # noqa: BLE001 - the extension may be mid-rebuild
            if i == retries - 1:
                raise
            print(f"# selfsense import failed ({e!r}); retrying in {wait} s", file=sys.stderr)
            time.sleep(wait)
    raise RuntimeError("unreachable")


def make_block(dtype: str, channels: int) -> np.ndarray:
    """(2*BLOCK, channels): the tone over two period-aligned blocks, exact phase reduction."""
    s = np.arange(BLOCK, dtype=np.int64)
    th = 2.0 * np.pi * ((s * F) % FS) / FS  # exact: (s*F) mod FS in integers
    x = np.empty((BLOCK, channels))
    for c in range(channels):
        x[:, c] = AMP[c % 2] * np.cos(th + PHI[c % 2])
    if dtype == "int16":
        x = np.round(x).astype(np.int16)
    return np.ascontiguousarray(np.concatenate([x, x]))


def soak(selfsense, args, algorithm: str) -> bool:
    n_total = int(args.samples)
    block = make_block(args.dtype, args.channels)
    det = selfsense.PhaseDetector(F, FS, args.window_length, args.hop, args.channels, algorithm)
    rng = np.random.default_rng(args.seed)
    x0 = None
    max_amp = np.zeros(args.channels)
    max_ph = np.zeros(args.channels)
    max_abs = np.zeros(args.channels)
    worst_k = np.zeros(args.channels, dtype=np.int64)
    max_resid = np.zeros(args.channels)
    from fractions import Fraction

    d_r = Fraction(F / FS) - Fraction(
        F, FS
    )  # the detector's float f/fs minus the tone's exact f/fs
    d_r_num, d_r_den = d_r.numerator, d_r.denominator
    windows = 0
    fed = 0
    calls = 0
    t0 = time.perf_counter()
    t_proc = 0.0
    next_report = n_total / args.reports
    print(
        f"\n== {algorithm}, {args.dtype}, {args.channels} ch, N = {args.window_length}, H = {args.hop}, "
        f"{n_total:.3g} samples per channel, chunk {args.chunk}{' with jitter' if args.jitter else ''}"
    )
    while fed < n_total:
        size = args.chunk
        if args.jitter and calls % 16 == 15:
            size = int(rng.integers(0, 5000))
        size = min(size, n_total - fed, BLOCK)
        off = fed % BLOCK
        chunk = block[off : off + size]
        ta = time.perf_counter()
        out = det.process(chunk)
        t_proc += time.perf_counter() - ta
        calls += 1
        fed += size
        if out.shape[0]:
            if x0 is None:
                x0 = out[0].copy()
                a0 = np.abs(x0)
                exact = np.array(
                    [AMP[c % 2] * np.exp(1j * PHI[c % 2]) for c in range(args.channels)]
                )
                print(
                    f"   window 0: |X| = {np.array2string(a0, precision=6)}, arg X = "
                    f"{np.array2string(np.angle(x0), precision=9)} rad "
                    f"(tone: {np.array2string(np.abs(exact), precision=1)}, {np.array2string(np.angle(exact), precision=3)}; "
                    f"|X0 - A e^(jφ)|/A = {np.array2string(np.abs(x0 - exact) / np.abs(exact), precision=2)})"
                )
            ratio = out / x0
            amp = np.abs(np.abs(out) - a0) / a0
            ph = np.abs(np.angle(ratio))
            dev = np.abs(out - x0) / a0
            for c in range(args.channels):
                i = int(np.argmax(dev[:, c]))
                if dev[i, c] > max_abs[c]:
                    max_abs[c] = dev[i, c]
                    worst_k[c] = windows + i
            # Phase left after removing the predicted linear term 2π·Δr·kH (exact rational phase).
            ks = np.arange(windows, windows + out.shape[0], dtype=object) * args.hop
            pred = (
                np.array([float(((d_r_num * int(s)) % d_r_den) / d_r_den) for s in ks])
                if args.residual
                else None
            )
            if pred is not None:
                resid = np.abs(np.angle(ratio * np.exp(2j * np.pi * pred)[:, None]))
                max_resid = np.maximum(max_resid, resid.max(axis=0))
            max_amp = np.maximum(max_amp, amp.max(axis=0))
            max_ph = np.maximum(max_ph, ph.max(axis=0))
            windows += out.shape[0]
        if fed >= next_report or fed >= n_total:
            el = time.perf_counter() - t0
            print(
                f"   {fed:>14,} samples  {windows:>12,} windows  {el:7.1f} s  "
                f"{fed / max(t_proc, 1e-12) / 1e6:7.0f} M samples/s in process()  "
                f"max amp dev {max_amp.max():.2e}  max phase dev {max_ph.max():.2e} rad  "
                f"max |Xk-X0|/|X0| {max_abs.max():.2e}",
                flush=True,
            )
            next_report += n_total / args.reports
    el = time.perf_counter() - t0
    expect_windows = max((n_total - args.window_length) // args.hop + 1, 0)
    ok_count = windows == expect_windows and det.samples_seen == n_total
    ok = ok_count and bool(max_amp.max() <= args.tol and max_ph.max() <= args.tol)
    print(
        f"   {calls:,} calls, {windows:,} windows (expected {expect_windows:,}), samples_seen {det.samples_seen:,}; "
        f"{el:.1f} s wall, {t_proc:.1f} s in process() = {n_total / max(t_proc, 1e-12) / 1e6:.0f} M samples/s per channel"
    )
    # The detector's frequency is the float f/fs; the tone's is the exact rational f/fs. Their
    # difference makes the phase of window k move by 2π·(r_float − f/fs)·kH: a linear drift
    # that is the defined behaviour, not accumulated rounding. Show it next to the measurement.
    last_start = max(windows - 1, 0) * args.hop
    print(
        f"   float(f/fs) - f/fs = {float(d_r):.3e} cycles/sample: predicted phase offset of the last window "
        f"(sample {last_start:,}) 2π·Δr·kH = {abs(float(2 * math.pi * d_r * last_start)):.3e} rad"
    )
    for c in range(args.channels):
        print(
            f"   ch {c}: max amplitude rel dev {max_amp[c]:.3e}, max phase dev {max_ph[c]:.3e} rad, "
            f"max |Xk-X0|/|X0| {max_abs[c]:.3e} (window {worst_k[c]:,}, starting at sample {worst_k[c] * args.hop:,})"
            + (
                f"; max phase residual after removing 2π·Δr·kH: {max_resid[c]:.3e} rad"
                if args.residual
                else ""
            )
        )
    print(
        f"   {'PASS' if ok else 'FAIL'}: {algorithm}: amplitude and phase within {args.tol:g} of window 0 over "
        f"{n_total:.3g} samples" + ("" if ok_count else " (window/sample count mismatch!)")
    )
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description="Drift soak of selfsense.PhaseDetector")
    ap.add_argument("--samples", type=float, default=1e9, help="samples per channel (default 1e9)")
    ap.add_argument("--dtype", choices=("int16", "float64"), default="int16")
    ap.add_argument("--channels", type=int, default=2)
    ap.add_argument("--window-length", type=int, default=1000)
    ap.add_argument("--hop", type=int, default=None, help="default: window length")
    ap.add_argument("--algorithm", choices=("iq", "goertzel", "both"), default="both")
    ap.add_argument("--chunk", type=int, default=BLOCK, help=f"frames per call (≤ {BLOCK})")
    ap.add_argument(
        "--no-jitter", dest="jitter", action="store_false", help="no random-length calls"
    )
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--reports", type=int, default=10, help="progress lines per run")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument(
        "--no-residual",
        dest="residual",
        action="store_false",
        help="skip the residual-phase diagnostic (exact rational arithmetic per window, ~1 µs each)",
    )
    args = ap.parse_args()
    if args.hop is None:
        args.hop = args.window_length
    if (args.window_length * F) % FS:
        ap.error(
            "window_length must hold a whole number of cycles (multiple of 100) for a stationary phasor"
        )
    args.chunk = max(1, min(args.chunk, BLOCK))
    selfsense = import_selfsense()
    algs = ("iq", "goertzel") if args.algorithm == "both" else (args.algorithm,)
    results = [soak(selfsense, args, a) for a in algs]
    verdict = all(results)
    per = ", ".join(f"{a}: {'PASS' if r else 'FAIL'}" for a, r in zip(algs, results, strict=True))
    print(f"\nVERDICT: {'PASS' if verdict else 'FAIL'} ({per})")
    return 0 if verdict else 1


if __name__ == "__main__":
    sys.exit(main())
