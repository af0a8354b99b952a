#!/usr/bin/env python3
"""Benchmark ``selfsense.PhaseDetector`` against its Python peers, in one run.

The target case: 2 channels, fs = 1 MHz, f = 10 kHz, N = H = 1000, rectangular
window. Every peer computes the same phasors ``X_k = (2/N) sum_n x[kH+n] exp(-2j pi f (kH+n)/fs)``
from the same int16 data (and its exact float64 copy); their outputs are checked against
each other inside the run, and the run fails if any disagrees.

Peers
-----
* ``reference``: the pure-Python :class:`selfsense.reference.demod.ReferencePhaseDetector`
  on a small slice (a few windows), extrapolated per pair: labelled as such.
* ``numpy``: the fastest numpy formulation found among a few batched-matrix-product forms
  over windows (float64; the int16 -> float64 cast is inside the timed region, into a
  reused buffer), with BLAS limited to 1 thread (threadpoolctl) and with its default
  threads.
* ``fastgoertzel``: 2.0, ``goertzel_sliding_batch_complex(x_c, N, [f], step=H, fs=fs)``: its
  windowed batch API on one contiguous float64 channel per call (two calls per pair of
  channels, both timed), ``threads=1`` and default threads. The planar float64 copy it
  needs is made outside the timed region, and its own scaling/phase-referencing is not
  asked of it (the check applies ``(2/N)·e^{-j2π f kH/fs}`` afterwards): both favour it.
* ``selfsense``: ``PhaseDetector(..., algorithm="iq"|"goertzel").process(x)`` with x the
  (n, 2) int16 array, or its (n, 2) float64 copy. One thread.

Sizes: in L2 (64 000 frames: 256 KB of int16, 1 MB of float64, so that numpy's float64
copy fits the 2 MB L2 too), in cache (256 000 frames: 1 MB of int16, 4 MB of float64) and
out of cache (32 000 000 frames: 128 MB of int16, 512 MB of float64; ``--ooc-frames``).
``--quick``: 64 000 and 4 000 000 frames (the large one is then *not* out of cache), fewer
repetitions.

Streaming: the per-call cost of ``process`` on a 1000-frame 2-channel chunk (state carried
across calls), median over many calls, against fastgoertzel's ``GoertzelFilter``
(push + result_complex + reset per 1000-sample block per channel) and a plain numpy
per-block formulation.

Output: markdown tables on stdout; ``--json FILE`` writes every figure and the machine
information. ``--criterion DIR`` also prints a summary of a criterion run (the
``target/criterion`` folder of ``cargo bench -p selfsense-core --bench demod``).

To benchmark numpy fairly, run with the OpenBLAS overrides removed for this command only::

    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE python benches/bench_detector.py --json bench.json

(the BLAS kernel that then runs is recorded from threadpoolctl).
"""

from __future__ import annotations

import argparse
import cmath
import glob
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

FS = 1_000_000
F = 10_000
N = 1000
H = 1000
C = 2
CHUNK = 1000
TOL = 1e-9  # max |difference| / max |X| accepted between any two peers


# --------------------------------------------------------------------------------------
# Imports that may be briefly unavailable while the extension is being rebuilt
# --------------------------------------------------------------------------------------
def import_selfsense(retries: int = 30, wait: float = 5.0) -> Any:
    for i in range(retries):
        try:
            import selfsense

            selfsense.PhaseDetector(F, FS, N, H, C)
            return selfsense
        except Exception as e:  # noqa: BLE001 - rebuilt under our feet: wait and retry
            if i == retries - 1:
                raise
            print(f"# selfsense import failed ({e!r}); retrying in {wait} s", file=sys.stderr)
            time.sleep(wait)
    raise RuntimeError("unreachable")


def reference_detector_factory() -> tuple[Callable[[], Any], str]:
    """The pure-Python reference peer: the real module if present, else a labelled stand-in."""
    try:
        from selfsense.reference.demod import ReferencePhaseDetector

        return (
            lambda: ReferencePhaseDetector(F, FS, N, H, C, "iq")
        ), "selfsense.reference.demod.ReferencePhaseDetector"
    except Exception:  # noqa: BLE001
        return (
            lambda: _StandInReference()
        ), "stand-in loop in bench_detector.py (reference module not importable)"


class _StandInReference:
    """STAND-IN for the pure-Python reference (used only if selfsense.reference.demod is
    missing): plain loops over math/cmath, exact integer phase reduction."""

    def __init__(self) -> None:
        r = Fraction(F / FS)
        self.p, self.q = r.numerator, r.denominator
        self.total = 0

    def process(self, x: np.ndarray) -> list[list[complex]]:
        rows = x.tolist()
        out = []
        for k in range(len(rows) // N):
            acc = [0j] * C
            for n in range(N):
                s = self.total + k * N + n
                ph = cmath.exp(-2j * math.pi * (((self.p * s) % self.q) / self.q))
                fr = rows[k * N + n]
                for c in range(C):
                    acc[c] += fr[c] * ph
            out.append([2.0 / N * a for a in acc])
        self.total += len(rows)
        return out


# --------------------------------------------------------------------------------------
# Machine information
# --------------------------------------------------------------------------------------
def sh(cmd: str) -> str:
    try:
        return subprocess.run(
            cmd, shell=True, capture_output=True, text=True, timeout=10
        ).stdout.strip()
    except Exception:  # noqa: BLE001
        return ""


def cpu_busy(seconds: float = 1.0) -> float:
    """Percent of all cores busy over ``seconds`` (/proc/stat), i.e. load from other processes."""

    def snap() -> tuple[int, int]:
        with open("/proc/stat") as fh:
            v = [int(t) for t in fh.readline().split()[1:]]
        idle = v[3] + (v[4] if len(v) > 4 else 0)
        return sum(v), idle

    try:
        a = snap()
        time.sleep(seconds)
        b = snap()
        return 100.0 * (1 - (b[1] - a[1]) / max(b[0] - a[0], 1))
    except OSError:
        return float("nan")


def machine_info(selfsense: Any) -> dict[str, Any]:
    cpu = ""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = sh("awk '/MemTotal/ {printf \"%.1f GiB\", $2/1048576}' /proc/meminfo")
    import fastgoertzel

    blas = [
        {
            k: d.get(k)
            for k in (
                "internal_api",
                "prefix",
                "version",
                "architecture",
                "num_threads",
                "threading_layer",
            )
        }
        for d in threadpool_info()
    ]
    here = os.path.dirname(os.path.abspath(__file__))
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "memory": mem,
        "caches": sh("lscpu | grep -E '^L[123]' | tr -s ' '").replace("\n", "; "),
        "kernel": platform.release(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "fastgoertzel": getattr(fastgoertzel, "__version__", "?"),
        "selfsense": getattr(selfsense, "__version__", "?"),
        "selfsense_git": sh(f"git -C {here} rev-parse --short HEAD")
        + (" (dirty)" if sh(f"git -C {here} status --porcelain -uno") else ""),
        "rustc": sh("rustc --version"),
        "threadpools": blas,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE", "(unset)"),
        "OPENBLAS_L2_SIZE": os.environ.get("OPENBLAS_L2_SIZE", "(unset)"),
        "load_before": sh("cat /proc/loadavg"),
        "cpu_busy_before_pct": cpu_busy(),
        "top_before": sh("ps -eo pcpu,comm --sort=-pcpu --no-headers | head -5").replace(
            "\n", "; "
        ),
    }


# --------------------------------------------------------------------------------------
# Data and exact phase reference
# --------------------------------------------------------------------------------------
def make_data(frames: int, seed: int = 1) -> np.ndarray:
    """(frames, 2) int16: two tones at f (f/fs = 1/100) plus dither, ADC-code scale. A
    period-aligned block is generated once and tiled."""
    block = 100_000
    rng = np.random.default_rng(seed)
    t = np.arange(block)
    th = 2 * np.pi * ((t * F) % FS) / FS
    x = np.empty((block, 2))
    x[:, 0] = 12000.0 * np.cos(th + 0.3) + 40.0 * rng.standard_normal(block)
    x[:, 1] = 9000.0 * np.cos(th - 1.1) + 40.0 * rng.standard_normal(block)
    blk = np.round(x).astype(np.int16)
    reps = -(-frames // block)
    return np.ascontiguousarray(np.tile(blk, (reps, 1))[:frames])


def rotations(k0: int, m: int) -> np.ndarray:
    """``(2/N) · exp(-2j π frac(r · kH))`` for windows k0..k0+m-1, exact integer reduction."""
    r = Fraction(F, FS)
    s = (np.arange(k0, k0 + m, dtype=np.int64) * H * r.numerator) % r.denominator
    return (2.0 / N) * np.exp(-2j * np.pi * s / r.denominator)


def rotation(k: int) -> complex:
    r = Fraction(F, FS)
    return (2.0 / N) * cmath.exp(
        -2j * math.pi * ((k * H * r.numerator) % r.denominator) / r.denominator
    )


def tables() -> tuple[np.ndarray, np.ndarray]:
    n = np.arange(N)
    r = Fraction(F, FS)
    th = 2 * np.pi * ((n * r.numerator) % r.denominator) / r.denominator
    t2 = np.ascontiguousarray(np.stack([np.cos(th), -np.sin(th)]))  # (2, N)
    return t2, np.exp(-1j * th)


# --------------------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------------------
def timeit(
    fn: Callable[[], Any], min_time: float, min_reps: int = 3, max_reps: int = 200
) -> dict[str, float]:
    fn()  # warm-up (page faults, caches, lazy init)
    ts: list[float] = []
    t_start = time.perf_counter()
    while len(ts) < min_reps or (time.perf_counter() - t_start < min_time and len(ts) < max_reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return {"median_s": statistics.median(ts), "min_s": min(ts), "reps": len(ts)}


def time_per_call(fn: Callable[[int], Any], batch: int, batches: int) -> dict[str, float]:
    """Median over ``batches`` of the mean per-call time of ``batch`` consecutive calls."""
    for i in range(batch):
        fn(i)
    per: list[float] = []
    i = 0
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(batch):
            fn(i)
            i += 1
        per.append((time.perf_counter() - t0) / batch)
    return {"median_s": statistics.median(per), "min_s": min(per), "calls": batch * batches}


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    a = np.asarray(a)
    b = np.asarray(b)
    if a.shape != b.shape:
        raise AssertionError(f"shape mismatch {a.shape} vs {b.shape}")
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# --------------------------------------------------------------------------------------
# Peers on a whole buffer
# --------------------------------------------------------------------------------------
def numpy_variants(xi: np.ndarray) -> dict[str, Callable[[], np.ndarray]]:
    """Batched-matrix-product formulations over windows, each including the int16->float64
    cast (into a reused buffer), the complex combination, scaling and phase reference."""
    n = xi.shape[0]
    m = n // N
    t2, _ = tables()
    rot = rotations(0, m)
    buf = np.empty((m * N, C))
    bufT = np.empty((C, m * N))
    tb = np.zeros((N * C, 2 * C))  # block-diagonal table: one GEMM over (m, N*C)
    for c in range(C):
        tb[c::C, c] = t2[0]
        tb[c::C, C + c] = t2[1]
    src = xi[: m * N]

    def stacked() -> np.ndarray:  # (2, N) @ (m, N, C) -> (m, 2, C): one small GEMM per window
        np.copyto(buf, src)
        y = np.matmul(t2, buf.reshape(m, N, C))
        return (y[:, 0, :] + 1j * y[:, 1, :]) * rot[:, None]

    def blockdiag() -> np.ndarray:  # (m, N*C) @ (N*C, 2C): one large GEMM
        np.copyto(buf, src)
        y = buf.reshape(m, N * C) @ tb
        return (y[:, :C] + 1j * y[:, C:]) * rot[:, None]

    def planar() -> np.ndarray:  # cast+transpose to (C, n), then (C*m, N) @ (N, 2): one GEMM
        np.copyto(bufT, src.T)
        y = bufT.reshape(C * m, N) @ t2.T
        z = (y[:, 0] + 1j * y[:, 1]).reshape(C, m).T
        return z * rot[:, None]

    _, e1 = tables()

    def complex_table() -> np.ndarray:  # the literal form: complex table (N,) @ (m, N, C) -> (m, C)
        np.copyto(buf, src)
        return np.matmul(e1, buf.reshape(m, N, C)) * rot[:, None]

    return {
        "complex table (N,)@(m,N,C)": complex_table,
        "stacked matmul (2,N)@(m,N,C)": stacked,
        "block-diag GEMM (m,N·C)@(N·C,2C)": blockdiag,
        "planar GEMM (C·m,N)@(N,2)": planar,
    }


def run_buffer(
    label: str, xi: np.ndarray, selfsense: Any, ref_factory: Callable[[], Any], quick: bool
) -> dict[str, Any]:
    import fastgoertzel as fg

    n = xi.shape[0]
    m = n // N
    pairs = m * N
    xf = xi.astype(np.float64)
    min_time = 0.3 if quick else 1.5
    rows: list[dict[str, Any]] = []
    errs: dict[str, float] = {}

    # selfsense: the baseline output all others are checked against.
    base = selfsense.PhaseDetector(F, FS, N, H, C, "iq").process(xf)
    assert base.shape == (m, C)

    def add(
        name: str,
        t: dict[str, float],
        out: Any,
        note: str = "",
        extrapolated: bool = False,
        npairs: int = pairs,
    ) -> None:
        if out is not None:
            e = rel_err(out, base[: np.asarray(out).shape[0]])
            errs[name] = e
            if not e <= TOL:
                raise AssertionError(
                    f"{label}: {name} disagrees with selfsense: rel err {e:.3g} > {TOL}"
                )
        ns = t["median_s"] / npairs * 1e9
        rows.append(
            {
                "peer": name,
                "ns_per_pair": ns,
                "mpairs_s": 1e3 / ns,
                "ns_per_pair_best": t["min_s"] / npairs * 1e9,
                "median_s": t["median_s"],
                "reps": t.get("reps"),
                "note": note,
                "extrapolated": extrapolated,
                "max_rel_err": errs.get(name),
            }
        )

    # (a) pure-Python reference on a slice.
    k_ref = 3 if quick else 10
    sl = xi[: k_ref * N]

    def ref_run() -> Any:
        return ref_factory().process(sl)

    t0 = time.perf_counter()
    ref_out = np.array(ref_run(), dtype=np.complex128)
    t_ref = time.perf_counter() - t0
    reps_ref = [t_ref]
    for _ in range(1 if quick else 2):
        t0 = time.perf_counter()
        ref_run()
        reps_ref.append(time.perf_counter() - t0)
    add(
        "pure-Python reference (extrapolated)",
        {"median_s": statistics.median(reps_ref), "min_s": min(reps_ref), "reps": len(reps_ref)},
        ref_out,
        note=f"timed on the first {k_ref} windows ({k_ref * N} pairs), per-pair cost extrapolated",
        extrapolated=True,
        npairs=k_ref * N,
    )

    # (b) numpy batched, fastest formulation, 1 thread and default threads.
    variants = numpy_variants(xi)
    for threads, tag in ((1, "1 thread"), (None, "default threads")):
        best = None
        tried = {}
        with threadpool_limits(limits=threads, user_api="blas"):
            for vname, fn in variants.items():
                t = timeit(fn, min_time / 3, min_reps=3)
                tried[vname] = t["median_s"] / pairs * 1e9
                if best is None or t["median_s"] < best[1]["median_s"]:
                    best = (vname, t, fn)
            assert best is not None
            out = best[2]()
            t = timeit(best[2], min_time)  # re-time the winner alone
        nt = threadpool_info()[0].get("num_threads") if threads is None else 1
        add(
            f"numpy batched, {tag}",
            t,
            out,
            note=f"fastest: {best[0]}; BLAS threads {nt}; tried (ns/pair): "
            + ", ".join(f"{k} {v:.2f}" for k, v in tried.items()),
        )

    # (c) fastgoertzel windowed batch, one float64 channel per call.
    chans = [np.ascontiguousarray(xf[:pairs, c]) for c in range(C)]
    fg_out = [np.empty((m, 1), dtype=np.complex128) for _ in range(C)]
    rot = rotations(0, m)
    for threads, tag in ((1, "threads=1"), (None, "default threads")):

        def fg_run(threads: int | None = threads) -> None:
            for c in range(C):
                fg.goertzel_sliding_batch_complex(
                    chans[c], N, [F], step=H, fs=FS, threads=threads, out=fg_out[c]
                )

        fg_run()
        check = np.stack([fg_out[c][:, 0] for c in range(C)], axis=1) * rot[:, None]
        t = timeit(fg_run, min_time)
        add(
            f"fastgoertzel sliding_batch_complex, {tag}",
            t,
            check,
            note="float64 planar channels (copy made outside timing), 2 calls per pair of channels, preallocated out",
        )

    # (d) selfsense.
    for alg in ("iq", "goertzel"):
        for dtype, x in (("int16", xi), ("float64", xf)):
            det = selfsense.PhaseDetector(F, FS, N, H, C, alg)
            out = det.process(x)  # windows 0..m-1 of the stream: phase reference as base

            def run(det: Any = det, x: Any = x) -> Any:
                return det.process(x)  # n is a multiple of H: the same windows every call

            t = timeit(run, min_time)
            add(f"selfsense {alg} {dtype}", t, out, note="1 thread, (n, 2) C-contiguous input")

    return {
        "label": label,
        "frames": n,
        "bytes_int16": xi.nbytes,
        "bytes_float64": xf.nbytes,
        "rows": rows,
    }


# --------------------------------------------------------------------------------------
# Streaming: per-call cost on a 1000-frame 2-channel chunk
# --------------------------------------------------------------------------------------
def run_stream(selfsense: Any, quick: bool) -> dict[str, Any]:
    import fastgoertzel as fg

    nchunks = 64
    xi = make_data(nchunks * CHUNK, seed=2)
    xf = xi.astype(np.float64)
    ci = [xi[k * CHUNK : (k + 1) * CHUNK] for k in range(nchunks)]
    cf = [xf[k * CHUNK : (k + 1) * CHUNK] for k in range(nchunks)]
    planar = [[np.ascontiguousarray(cf[k][:, c]) for c in range(C)] for k in range(nchunks)]
    batch, batches = (200, 30) if quick else (500, 200)
    rows: list[dict[str, Any]] = []
    base = selfsense.PhaseDetector(F, FS, N, H, C, "iq").process(xf)  # (64, 2)

    def add(
        name: str, t: dict[str, float], note: str, per: str = "chunk of 1000 frames x 2 channels"
    ) -> None:
        rows.append(
            {
                "peer": name,
                "us_per_call": t["median_s"] * 1e6,
                "us_best": t["min_s"] * 1e6,
                "calls": t["calls"],
                "unit": per,
                "note": note,
            }
        )

    for alg in ("iq", "goertzel"):
        for dtype, chunks in (("int16", ci), ("float64", cf)):
            det = selfsense.PhaseDetector(F, FS, N, H, C, alg)
            got = np.concatenate([det.process(chunks[k]) for k in range(nchunks)])
            e = rel_err(got, base)
            if not e <= TOL:
                raise AssertionError(f"stream: selfsense {alg} {dtype} disagrees: {e}")
            det = selfsense.PhaseDetector(F, FS, N, H, C, alg)

            def call(i: int, det: Any = det, chunks: Any = chunks) -> Any:
                return det.process(chunks[i % nchunks])

            add(
                f"selfsense {alg} {dtype} process()",
                time_per_call(call, batch, batches),
                f"one call, (1000, 2) {dtype} in, (1, 2) complex128 out; state carried; max rel err {e:.1e}",
            )

    # fastgoertzel streaming filter: push + result_complex + reset, per block per channel.
    flt = fg.GoertzelFilter(F, fs=FS)
    got = np.empty((nchunks, C), dtype=np.complex128)
    for k in range(nchunks):
        for c in range(C):
            flt.push(planar[k][c])
            got[k, c] = flt.result_complex() * rotation(k)
            flt.reset()
    e = rel_err(got, base)
    if not e <= TOL:
        raise AssertionError(f"stream: fastgoertzel GoertzelFilter disagrees: {e}")

    def fg_call(i: int) -> Any:
        flt.push(planar[i % nchunks][0])
        z = flt.result_complex()
        flt.reset()
        return z

    t = time_per_call(fg_call, batch, batches)
    add(
        "fastgoertzel GoertzelFilter, 1 channel",
        t,
        f"push(1000 float64) + result_complex() + reset(); no scaling/phase reference; max rel err {e:.1e}",
        per="block of 1000 samples, ONE channel",
    )
    add(
        "fastgoertzel GoertzelFilter, 2 channels (2x)",
        {k: v * 2 if k != "calls" else v for k, v in t.items()},
        "twice the per-channel figure: the cost of one 2-channel chunk",
    )

    # numpy per block: the same phasors from one chunk, exact phase reference.
    t2, e1 = tables()
    r = Fraction(F, FS)

    def np_mixed(i: int) -> Any:
        y = t2 @ ci[i % nchunks]  # int16 upcast inside matmul
        return (y[0] + 1j * y[1]) * (
            (2.0 / N)
            * cmath.exp(-2j * math.pi * ((i * H * r.numerator) % r.denominator) / r.denominator)
        )

    def np_cast(i: int) -> Any:
        y = t2 @ ci[i % nchunks].astype(np.float64)
        return (y[0] + 1j * y[1]) * (
            (2.0 / N)
            * cmath.exp(-2j * math.pi * ((i * H * r.numerator) % r.denominator) / r.denominator)
        )

    def np_complex(i: int) -> Any:
        return (e1 @ ci[i % nchunks]) * (
            (2.0 / N)
            * cmath.exp(-2j * math.pi * ((i * H * r.numerator) % r.denominator) / r.denominator)
        )

    best = None
    with threadpool_limits(limits=1, user_api="blas"):
        for nm, fn in (
            ("t2 @ chunk (int16 upcast in matmul)", np_mixed),
            ("t2 @ chunk.astype(f64)", np_cast),
            ("complex table @ chunk", np_complex),
        ):
            got = np.array([fn(k) for k in range(nchunks)])
            e = rel_err(got, base)
            if not e <= TOL:
                raise AssertionError(f"stream: numpy {nm} disagrees: {e}")
            t = time_per_call(fn, batch, max(batches // 2, 10))
            if best is None or t["median_s"] < best[1]["median_s"]:
                best = (nm, t, e)
    assert best is not None
    add(
        "numpy per block, int16 chunk",
        best[1],
        f"fastest: {best[0]} + exact phase reference; 1 BLAS thread; max rel err {best[2]:.1e}",
    )
    return {"rows": rows}


# --------------------------------------------------------------------------------------
# Criterion summary
# --------------------------------------------------------------------------------------
def criterion_summary(root: str) -> list[dict[str, Any]]:
    out = []
    for bj in sorted(glob.glob(os.path.join(root, "**", "new", "benchmark.json"), recursive=True)):
        try:
            with open(bj) as fh:
                b = json.load(fh)
            with open(os.path.join(os.path.dirname(bj), "estimates.json")) as fh:
                est = json.load(fh)
        except (OSError, ValueError):
            continue
        med_ns = est["median"]["point_estimate"]
        elems = (b.get("throughput") or {}).get("Elements")
        out.append(
            {
                "id": b["full_id"],
                "median_ns": med_ns,
                "ci_ns": [
                    est["median"]["confidence_interval"]["lower_bound"],
                    est["median"]["confidence_interval"]["upper_bound"],
                ],
                "elements": elems,
                "melem_s": elems / med_ns * 1e3 if elems else None,
                "ns_per_elem": med_ns / elems if elems else None,
            }
        )
    order = {"block": 0, "stream": 1}
    out.sort(
        key=lambda r: (order.get(r["id"].split("/")[0], 9), "out_of_cache" in r["id"], r["id"])
    )
    return out


def fmt_time(ns: float) -> str:
    if ns < 1e3:
        return f"{ns:.0f} ns"
    if ns < 1e6:
        return f"{ns / 1e3:.2f} µs"
    if ns < 1e9:
        return f"{ns / 1e6:.2f} ms"
    return f"{ns / 1e9:.2f} s"


def print_criterion(rows: list[dict[str, Any]]) -> None:
    print("\n### Criterion (Rust core, `cargo bench -p selfsense-core --bench demod`)\n")
    print(
        "Elements = frames (sample-pairs for 2 ch, samples for 1 ch); median of criterion's samples.\n"
    )
    print("| benchmark | median time | M elements/s | ns/element |")
    print("|---|---:|---:|---:|")
    for r in rows:
        me = f"{r['melem_s']:.0f}" if r["melem_s"] else ""
        ne = f"{r['ns_per_elem']:.3f}" if r["ns_per_elem"] else ""
        print(f"| `{r['id']}` | {fmt_time(r['median_ns'])} | {me} | {ne} |")


# --------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------
def print_buffer(res: dict[str, Any]) -> None:
    rows = res["rows"]
    ours = {r["peer"]: r for r in rows if r["peer"].startswith("selfsense")}
    oi = ours["selfsense iq int16"]["ns_per_pair"]
    of = ours["selfsense iq float64"]["ns_per_pair"]
    print(
        f"\n### {res['label']}: {res['frames']:,} frames x 2 channels "
        f"({res['bytes_int16'] / 1e6:.1f} MB int16, {res['bytes_float64'] / 1e6:.1f} MB float64)\n"
    )
    print(
        "| peer | M pairs/s | ns/pair | best ns/pair | ours iq int16 ÷ peer | ours iq f64 ÷ peer | max rel err vs ours | notes |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for r in rows:
        mps = r["mpairs_s"]
        mtxt = f"{mps:.3f}" if mps < 1 else f"{mps:.1f}" if mps < 100 else f"{mps:.0f}"
        err = "" if r["max_rel_err"] is None else f"{r['max_rel_err']:.1e}"
        print(
            f"| {r['peer']} | {mtxt} | {r['ns_per_pair']:.3f} | {r['ns_per_pair_best']:.3f} | "
            f"{r['ns_per_pair'] / oi:.2f}x | {r['ns_per_pair'] / of:.2f}x | {err} | {r['note']} |"
        )


def print_stream(res: dict[str, Any]) -> None:
    print(
        "\n### Streaming: one call per 1000-frame chunk (median over batches of consecutive calls)\n"
    )
    print("| peer | µs per call | best µs | unit | notes |")
    print("|---|---:|---:|---|---|")
    for r in res["rows"]:
        print(
            f"| {r['peer']} | {r['us_per_call']:.2f} | {r['us_best']:.2f} | {r['unit']} | {r['note']} |"
        )


def targets(results: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    for buf in results["buffers"]:
        rows = {r["peer"]: r for r in buf["rows"]}
        ours = rows["selfsense iq int16"]
        out.append(
            {
                "target": f"≥ 500 M sample-pairs/s, int16 2-ch, one core ({buf['label']})",
                "measured": f"{ours['mpairs_s']:.0f} M pairs/s (best-of: {1e3 / ours['ns_per_pair_best']:.0f})",
                "met": ours["mpairs_s"] >= 500,
            }
        )
        for peer, what in (
            ("numpy batched, 1 thread", "numpy batched"),
            ("fastgoertzel sliding_batch_complex, threads=1", "fastgoertzel windowed batch"),
        ):
            p = rows[peer]
            sp = p["ns_per_pair"] / ours["ns_per_pair"]
            spb = p["ns_per_pair_best"] / ours["ns_per_pair_best"]
            out.append(
                {
                    "target": f"≥ 2x {what}, single-threaded ({buf['label']})",
                    "measured": f"{sp:.2f}x ({ours['mpairs_s']:.0f} vs {p['mpairs_s']:.0f} M pairs/s); best-of: {spb:.2f}x",
                    "ratio": sp,
                    "ratio_best": spb,
                    "met": sp >= 2,
                }
            )
    srows = {r["peer"]: r for r in results["stream"]["rows"]}
    s = srows["selfsense iq int16 process()"]
    out.append(
        {
            "target": "streaming: ≤ 3 µs per 1000-frame 2-ch chunk, from Python (iq, int16)",
            "measured": f"{s['us_per_call']:.2f} µs (best batch: {s['us_best']:.2f})",
            "met": s["us_per_call"] <= 3.0,
        }
    )
    s = srows["selfsense iq float64 process()"]
    out.append(
        {
            "target": "streaming: ≤ 3 µs per 1000-frame 2-ch chunk, from Python (iq, float64)",
            "measured": f"{s['us_per_call']:.2f} µs (best batch: {s['us_best']:.2f})",
            "met": s["us_per_call"] <= 3.0,
        }
    )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, a few seconds")
    ap.add_argument("--json", metavar="FILE", help="write all figures and machine info as JSON")
    ap.add_argument(
        "--criterion",
        metavar="DIR",
        help="also summarise a criterion output folder (target/criterion)",
    )
    ap.add_argument("--skip-stream", action="store_true", help="skip the streaming case")
    ap.add_argument(
        "--ooc-frames",
        type=int,
        default=32_000_000,
        help="frames of the out-of-cache case (default 32e6: 128 MB int16, 512 MB float64)",
    )
    ap.add_argument(
        "--cargo",
        action="store_true",
        help="first run `cargo bench -p selfsense-core --bench demod` (CARGO_TARGET_DIR from the "
        "environment, default <repo>/target; its output goes to stderr) and summarise it",
    )
    ap.add_argument(
        "--soak",
        action="store_true",
        help="last, run benches/soak_detector.py (full 1e9 samples) and quote its verdict",
    )
    args = ap.parse_args()
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if args.cargo:
        tdir = os.path.abspath(os.environ.get("CARGO_TARGET_DIR") or os.path.join(repo, "target"))
        print(f"# cargo bench (CARGO_TARGET_DIR={tdir}) ...", file=sys.stderr, flush=True)
        subprocess.run(
            ["cargo", "bench", "-p", "selfsense-core", "--bench", "demod"],
            cwd=repo,
            env={**os.environ, "CARGO_TARGET_DIR": tdir},
            stdout=sys.stderr,
            check=True,
        )
        args.criterion = args.criterion or os.path.join(tdir, "criterion")

    selfsense = import_selfsense()
    ref_factory, ref_name = reference_detector_factory()
    info = machine_info(selfsense)
    info["reference_peer"] = ref_name
    mode = "quick" if args.quick else "full"
    sizes = (
        [("in cache", 64_000), ("large (quick: NOT out of cache)", 4_000_000)]
        if args.quick
        else [("in L2", 64_000), ("in cache", 256_000), ("out of cache", args.ooc_frames // N * N)]
    )

    t_start = time.time()
    results: dict[str, Any] = {
        "mode": mode,
        "case": {"fs": FS, "f": F, "N": N, "H": H, "C": C, "window": "rect"},
        "machine": info,
        "buffers": [],
    }
    for label, frames in sizes:
        xi = make_data(frames)
        results["buffers"].append(run_buffer(label, xi, selfsense, ref_factory, args.quick))
        del xi
    if not args.skip_stream:
        results["stream"] = run_stream(selfsense, args.quick)
    info["load_after"] = sh("cat /proc/loadavg")
    info["cpu_busy_after_pct"] = cpu_busy()
    info["top_after"] = sh("ps -eo pcpu,comm --sort=-pcpu --no-headers | head -5").replace(
        "\n", "; "
    )
    results["elapsed_s"] = time.time() - t_start

    print(f"## selfsense PhaseDetector benchmark ({mode})\n")
    print(
        f"Case: 2 channels, fs = {FS / 1e6:g} MHz, f = {F / 1e3:g} kHz, N = H = {N}, rectangular window. "
        f"Every row's output is checked against selfsense's (max rel err ≤ {TOL:g}).\n"
    )
    print(f"- CPU: {info['cpu']}, {info['cores']} cores, {info['memory']}; {info['caches']}")
    print(
        f"- Python {info['python']}, numpy {info['numpy']}, fastgoertzel {info['fastgoertzel']}, "
        f"selfsense {info['selfsense']} (git {info['selfsense_git']}), {info['rustc']}"
    )
    for tp in info["threadpools"]:
        print(
            f"- threadpool: {tp['internal_api']} {tp['version']} arch={tp['architecture']} threads={tp['num_threads']}"
        )
    print(
        f"- OPENBLAS_CORETYPE={info['OPENBLAS_CORETYPE']}, OPENBLAS_L2_SIZE={info['OPENBLAS_L2_SIZE']}"
    )
    print(f"- reference peer: {ref_name}")
    print(
        f"- load average before: {info['load_before']}; after: {info['load_after']}; "
        f"CPU busy (all cores, other processes) over 1 s before: {info['cpu_busy_before_pct']:.0f} %, after: {info['cpu_busy_after_pct']:.0f} %"
    )
    print(f"- busiest processes before: {info['top_before']}")
    for buf in results["buffers"]:
        print_buffer(buf)
    if "stream" in results:
        print_stream(results["stream"])
        results["targets"] = targets(results)
        print("\n### Targets\n")
        print("Judged on the medians; best-of figures (least disturbed by other load) alongside.\n")
        print("| target | measured | met? |")
        print("|---|---|---|")
        for t in results["targets"]:
            print(f"| {t['target']} | {t['measured']} | {'met' if t['met'] else 'MISSED'} |")
    if args.criterion:
        results["criterion"] = criterion_summary(args.criterion)
        print_criterion(results["criterion"])
    if args.soak:
        print("\n### Drift soak (`python benches/soak_detector.py`)\n", flush=True)
        soak = subprocess.run(
            [sys.executable, os.path.join(repo, "benches", "soak_detector.py")],
            capture_output=True,
            text=True,
        )
        keep = [
            ln
            for ln in soak.stdout.splitlines()
            if ln.startswith(("==", "VERDICT"))
            or "PASS" in ln
            or "FAIL" in ln
            or " ch " in ln
            or "calls," in ln
            or "predicted" in ln
        ]
        print("```\n" + "\n".join(keep) + "\n```")
        results["soak"] = {"returncode": soak.returncode, "stdout": soak.stdout}
    results["elapsed_s"] = time.time() - t_start
    print(f"\n({results['elapsed_s']:.0f} s)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
