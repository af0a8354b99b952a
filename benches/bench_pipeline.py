"""Fused pipeline throughput: selfsense against the best numpy pipeline and the pure-Python
reference, in one run, in cache and out of cache, with chunk-size and actuator-count sweeps.

The computation (the target case): two int16 channels at fs = 1 MHz, a 10 kHz sensing
sine, N = H = 1000 (1 kHz updates): demodulate, phasor-solve Ca, calibrate (polynomial),
first-order low-pass, PID. Every peer's Ca is checked against ours inside the run.

Usage::

    python benches/bench_pipeline.py [--quick] [--json FILE] [--plot FILE]

numpy runs with its default BLAS threads and again limited to one (threadpoolctl).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time

import numpy as np
from scipy.signal import lfilter
from selfsense import Circuit, Supply, forward
from selfsense._core import CalibrationMap
from selfsense.pipeline import PipelineBatch, build_pipeline, records
from threadpoolctl import threadpool_info, threadpool_limits

FS, F, N = 1e6, 1e4, 1000
RM, CT, RS = 31.1e3, 220e-12, 1.0
RPS, RPP, CF = 70.7, 6.4e9, 3000e-12
POLY = [0.0, 1e8]
PID = dict(kp=0.045, ki=0.9, kd=0.001, out_min=0.0, out_max=1.2)
CIRCUIT, SUPPLY = Circuit(rm=RM, ct=CT, rs=RS), Supply(rps=RPS, rpp=RPP, cf=CF)


def make_data(windows: int, seed: int = 0) -> np.ndarray:
    """int16 codes (windows*N, 2) whose Vm follows the forward model of a varying Ca."""
    rng = np.random.default_rng(seed)
    ca = 200e-12 + 50e-12 * np.sin(np.arange(windows) * 2 * np.pi / 200)
    vm = forward(ca, CIRCUIT, SUPPLY, F, 12.0).vm
    n = np.arange(N)
    e = np.exp(2j * np.pi * F * n / FS)  # 10 cycles per window: same phase every window
    x = np.empty((windows, N, 2), np.int16)
    x[:, :, 0] = np.round(12.0 * e.real * 1000)
    x[:, :, 1] = np.round((vm[:, None] * e[None, :]).real * 1000 + rng.normal(0, 2, (windows, N)))
    return x.reshape(-1, 2)


def ours(x: np.ndarray) -> np.ndarray:
    p = build_pipeline(
        F,
        FS,
        N,
        circuit=CIRCUIT,
        supply=SUPPLY,
        calibration=CalibrationMap.polynomial(POLY),
        filter_cutoff=5.0,
        pid=PID,
    )
    p.setpoint = 0.02
    return records(p.process(x))["ca"]


def numpy_pipeline(x: np.ndarray) -> np.ndarray:
    """The best numpy formulation we could write: one BLAS product demodulates every window."""
    m = len(x) // N
    n = np.arange(N)
    w = 2 * np.pi * F / FS
    table = np.stack([np.cos(w * n), -np.sin(w * n)], axis=1) * (2.0 / N)  # (N, 2)
    xf = x[: m * N].astype(np.float64).reshape(m, N, 2).transpose(0, 2, 1)  # (m, 2, N)
    iq = xf @ table  # (m, 2, 2): [channel, (re, im)]
    z = iq[..., 0] + 1j * iq[..., 1]
    rot = np.exp(-1j * w * N * np.arange(m))
    vnet, vm = z[:, 0] * rot, z[:, 1] * rot
    om = 2 * np.pi * F
    zsup = 1.0 / (1.0 / RPP + 1.0 / (RPS + 1.0 / (1j * om * CF)))
    im_ = vm / RM
    vj = vnet - vm
    ia = im_ - 1j * om * CT * vj
    zt = (vj - ia * zsup) / ia
    ca = -1.0 / (om * zt.imag)
    xs = np.polyval(POLY[::-1], ca)
    a = -math.expm1(-2 * math.pi * 5.0 * N / FS)
    xf_, _ = lfilter([a], [1.0, -(1.0 - a)], xs[1:], zi=[(1 - a) * xs[0]])
    xf_ = np.concatenate([[xs[0]], xf_])
    # PID: inherently sequential; a numpy user writes the loop (conditional anti-windup)
    dt = N / FS
    integ, prev, u = 0.0, None, np.empty(m)
    for k in range(m):
        y = xf_[k]
        e = 0.02 - y
        d = 0.0 if prev is None else -PID["kd"] * (y - prev) / dt
        i_new = integ + PID["ki"] * dt * e
        v = PID["kp"] * e + i_new + d
        if not ((v > 1.2 and e > 0) or (v < 0 and e < 0)):
            integ = i_new
        u[k] = min(max(PID["kp"] * e + integ + d, 0.0), 1.2)
        prev = y
    return ca


def reference_pipeline(x: np.ndarray) -> np.ndarray:
    from selfsense.reference.pipeline import ReferencePipeline

    ref = ReferencePipeline(F, FS, N, (RM, CT, RS, math.inf), (RPS, RPP, CF), POLY, 5.0, PID)
    ref.setpoint = 0.02
    return np.array([c for c, _ in ref.process(x.astype(np.float64))])


def best(fn, x, repeat):
    t = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(x)
        t = min(t, time.perf_counter() - t0)
    return t, out


def chunk_cost(x: np.ndarray, chunk: int, reps: int) -> float:
    p = build_pipeline(
        F,
        FS,
        N,
        circuit=CIRCUIT,
        supply=SUPPLY,
        calibration=CalibrationMap.polynomial(POLY),
        filter_cutoff=5.0,
        pid=PID,
    )
    p.setpoint = 0.02
    blocks = [
        np.ascontiguousarray(x[i : i + chunk]) for i in range(0, min(len(x), chunk * 64), chunk)
    ]
    proc = p.process
    t = math.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        for b in blocks:
            proc(b)
        t = min(t, (time.perf_counter() - t0) / len(blocks))
    return t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (seconds)")
    ap.add_argument("--json", help="write results to this file")
    ap.add_argument("--plot", help="write the chunk-size / actuator-count figure (PNG)")
    args = ap.parse_args()
    sizes = {"in cache (4 MB)": 1000, "out of cache (200 MB)": 50_000}
    if args.quick:
        sizes = {"in cache (4 MB)": 1000, "out of cache (40 MB)": 10_000}
    rows, res = (
        [],
        {
            "machine": {
                "cpu": platform.processor() or platform.machine(),
                "cores": os.cpu_count(),
                "blas": [(i.get("internal_api"), i.get("num_threads")) for i in threadpool_info()],
            }
        },
    )
    for label, windows in sizes.items():
        x = make_data(windows)
        pairs = len(x)
        t_ours, ca = best(ours, x, 5)
        t_np, ca_np = best(numpy_pipeline, x, 3)
        with threadpool_limits(1):
            t_np1, _ = best(numpy_pipeline, x, 3)
        err = float(np.max(np.abs(ca_np - ca) / ca))
        rows.append((label, "selfsense Pipeline (1 core)", pairs / t_ours, 1.0))
        rows.append((label, "numpy pipeline, default threads", pairs / t_np, t_np / t_ours))
        rows.append((label, "numpy pipeline, 1 thread", pairs / t_np1, t_np1 / t_ours))
        res[label] = dict(
            ours=pairs / t_ours,
            numpy=pairs / t_np,
            numpy_1thread=pairs / t_np1,
            max_rel_ca_diff=err,
        )
    small = make_data(20)
    t_ref, ca_ref = best(reference_pipeline, small, 1)
    t_o, ca_o = best(ours, small, 5)
    rows.append(
        (
            "20 windows (reference)",
            "pure-Python reference pipeline",
            len(small) / t_ref,
            t_ref / t_o,
        )
    )
    res["reference"] = dict(
        pairs_per_s=len(small) / t_ref, max_rel_ca_diff=float(np.max(np.abs(ca_ref - ca_o) / ca_o))
    )

    print(f"machine: {res['machine']}")
    print("\n| data | implementation | M sample-pairs/s | selfsense speed-up |")
    print("|---|---|---:|---:|")
    for label, name, thr, ratio in rows:
        print(f"| {label} | {name} | {thr / 1e6:.1f} | {ratio:.1f}x |")
    print(
        "\nCa agreement: numpy vs selfsense max rel diff "
        + ", ".join(
            f"{k}: {v['max_rel_ca_diff']:.1e}"
            for k, v in res.items()
            if isinstance(v, dict) and "max_rel_ca_diff" in v
        )
    )

    # streaming: per-call cost against chunk size
    x = make_data(200)
    chunks = [100, 1000, 10_000, 100_000] if not args.quick else [100, 1000, 10_000]
    cost = {c: chunk_cost(x, c, 5) for c in chunks}
    print("\n| chunk (sample-pairs) | µs per process() call | M sample-pairs/s |")
    print("|---:|---:|---:|")
    for c, t in cost.items():
        print(f"| {c} | {t * 1e6:.2f} | {c / t / 1e6:.1f} |")
    res["chunk_cost_us"] = {str(c): t * 1e6 for c, t in cost.items()}

    # many actuators: batch on 1 and 2 threads
    counts = [1, 4, 16, 64]
    per = 200 if not args.quick else 50
    scal = {}
    for k in counts:
        xs = np.stack([make_data(per, seed=i) for i in range(k)])
        pipes = [
            build_pipeline(
                F,
                FS,
                N,
                circuit=CIRCUIT,
                supply=SUPPLY,
                calibration=CalibrationMap.polynomial(POLY),
                filter_cutoff=5.0,
                pid=PID,
            )
            for _ in range(k)
        ]
        for th in (1, 2):
            b = PipelineBatch(pipes, threads=th)
            t, _ = best(b.process, xs, 5)
            scal[(k, th)] = xs.shape[0] * xs.shape[1] / t
    print("\n| actuators | 1 thread M pairs/s | 2 threads M pairs/s | 2-thread speed-up |")
    print("|---:|---:|---:|---:|")
    for k in counts:
        print(
            f"| {k} | {scal[(k, 1)] / 1e6:.0f} | {scal[(k, 2)] / 1e6:.0f} | {scal[(k, 2)] / scal[(k, 1)]:.2f}x |"
        )
    res["batch"] = {f"{k}x{th}": v for (k, th), v in scal.items()}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
        a1.semilogx(chunks, [c / t / 1e6 for c, t in cost.items()], "o-")
        a1.set_xlabel("chunk size (sample-pairs per call)")
        a1.set_ylabel("M sample-pairs/s")
        a1.set_title("streaming, one actuator")
        a1.grid(True, which="both", alpha=0.3)
        for th in (1, 2):
            a2.semilogx(
                counts, [scal[(k, th)] / 1e6 for k in counts], "o-", label=f"{th} thread(s)"
            )
        a2.set_xlabel("actuators in the batch")
        a2.set_ylabel("M sample-pairs/s (all actuators)")
        a2.set_title("PipelineBatch")
        a2.legend()
        a2.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)


if __name__ == "__main__":
    main()
