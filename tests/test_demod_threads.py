"""The GIL is released while large blocks are processed (above 32768 samples per call):
separate detectors in separate threads run at the same time and give the serial results."""

from __future__ import annotations

import math
import os
import threading
import time

import numpy as np
import pytest
import selfsense

FRAMES = 4_000_000  # per block: far above the 32768-sample threshold


def cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def blocks(seed: int, dtype: str, frames: int = FRAMES) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    if dtype == "int16":
        x = rng.integers(-32768, 32767, size=(frames, 2), dtype=np.int16)
    else:
        x = rng.standard_normal((frames, 2))
    # uneven chunks so the stream state crosses block boundaries mid-window
    cuts = [0, frames // 3 + 17, 2 * frames // 3 + 5, frames]
    return [x[a:b] for a, b in zip(cuts, cuts[1:], strict=False)]


def run(
    det: selfsense.PhaseDetector,
    xs: list[np.ndarray],
    out: list,
    i: int,
    barrier: threading.Barrier | None,
) -> None:
    if barrier is not None:
        barrier.wait()
    out[i] = np.concatenate([det.process(x) for x in xs])


def test_threaded_results_equal_serial_results() -> None:
    """Two threads, two differently configured detectors, three blocks each: bit-identical
    to running the same calls one after the other."""
    cfgs = [
        (
            dict(
                f=10_000.0,
                fs=1e6,
                window_length=1000,
                hop=250,
                channels=2,
                algorithm="iq",
                window="hann",
            ),
            "int16",
            1,
        ),
        (
            dict(
                f=12_345.6,
                fs=1e6,
                window_length=777,
                hop=777,
                channels=2,
                algorithm="goertzel",
                window="rect",
            ),
            "float64",
            2,
        ),
    ]
    data = [blocks(seed, dtype) for _, dtype, seed in cfgs]
    serial = []
    for (c, _, _), xs in zip(cfgs, data, strict=True):
        det = selfsense.PhaseDetector(**c)
        serial.append(np.concatenate([det.process(x) for x in xs]))
    out: list = [None, None]
    barrier = threading.Barrier(2)
    threads = [
        threading.Thread(target=run, args=(selfsense.PhaseDetector(**c), xs, out, i, barrier))
        for i, ((c, _, _), xs) in enumerate(zip(cfgs, data, strict=True))
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for got, want in zip(out, serial, strict=True):
        assert got is not None and got.shape == want.shape and got.shape[0] > 1000
        assert np.array_equal(got, want)


@pytest.mark.parametrize("algorithm", ["iq", "goertzel"])
def test_python_runs_while_a_large_block_is_processed(algorithm: str) -> None:
    """While a worker thread is inside one long ``process`` call, the main thread keeps
    executing Python bytecode. With the GIL held it could not run at all until the call
    returned; this holds on any number of cores (on one core the OS time-slices)."""
    x = np.random.default_rng(3).standard_normal((4 * FRAMES, 2))
    det = selfsense.PhaseDetector(10_000.0, 1e6, 1000, 1000, 2, algorithm)
    span: dict[str, float] = {}
    started = threading.Event()

    def worker() -> None:
        started.set()
        span["t0"] = time.perf_counter()
        det.process(x)
        span["t1"] = time.perf_counter()

    th = threading.Thread(target=worker)
    th.start()
    started.wait()
    stamps = []
    while th.is_alive():
        stamps.append(time.perf_counter())
    th.join()
    t0, t1 = span["t0"], span["t1"]
    assert t1 - t0 > 0.02, "the block is too small to observe anything"
    lo, hi = t0 + 0.25 * (t1 - t0), t1 - 0.25 * (t1 - t0)
    inside = sum(lo < s < hi for s in stamps)
    assert inside > 100, (
        f"main thread ran {inside} loop iterations in the middle half of a {t1 - t0:.3f} s call"
    )


def test_two_detectors_are_inside_process_at_the_same_time() -> None:
    """Concurrency shown without timing: two threads each make one long ``process`` call
    on their own detector, and a third (the main thread) samples which of them is inside
    its call. If the GIL were held during the call, the main thread could only run between
    calls (never while either is busy) and would never see both inside together; with the
    GIL released it sees that for most of the overlap. Independent of load and core count."""
    x = np.random.default_rng(9).integers(-32768, 32767, size=(20_000_000, 2), dtype=np.int16)
    dets = [selfsense.PhaseDetector(10_000.0, 1e6, 1000, 1000, 2, "goertzel") for _ in range(2)]
    inside = [False, False]
    spans: list[list[float]] = [[0.0, 0.0], [0.0, 0.0]]
    barrier = threading.Barrier(3)

    def worker(i: int) -> None:
        barrier.wait()
        inside[i] = True
        spans[i][0] = time.perf_counter()
        dets[i].process(x)
        spans[i][1] = time.perf_counter()
        inside[i] = False

    ths = [threading.Thread(target=worker, args=(i,)) for i in range(2)]
    for th in ths:
        th.start()
    barrier.wait()
    both: list[float] = []
    while any(th.is_alive() for th in ths):
        if inside[0] and inside[1]:
            both.append(time.perf_counter())
    for th in ths:
        th.join()
    shorter = min(b - a for a, b in spans)
    assert shorter > 0.02, "the calls are too short to observe anything"
    seen = (both[-1] - both[0]) if len(both) > 1 else 0.0
    assert len(both) > 100 and seen > 0.25 * shorter, (
        f"both threads seen inside process() {len(both)} times over {seen:.4f} s; "
        f"calls took {spans[0][1] - spans[0][0]:.3f} s and {spans[1][1] - spans[1][0]:.3f} s"
    )


@pytest.mark.skipif(cpus() < 2, reason="needs two cores to show parallel speed-up")
def test_two_threads_run_concurrently() -> None:
    """Wall time of two detectors in two threads versus one (the same work per thread):
    ideally 1x, 2x if the calls were serialised by the GIL. Other jobs share this machine,
    so the two are measured alternately for up to ~6 s, and we pass as soon as one
    two-thread run is below 1.7x the best single-thread run, or used > 1.3 CPU-seconds per
    wall-second (impossible for one thread at a time). If never seen and the machine is
    saturated (load average >= cores), the measurement is meaningless: skip, saying so."""
    xs = [blocks(s, "float64", 3 * FRAMES) for s in (5, 6)]

    def one() -> float:
        det = selfsense.PhaseDetector(10_000.0, 1e6, 1000, 1000, 2, "goertzel")
        t = time.perf_counter()
        for x in xs[0]:
            det.process(x)
        return time.perf_counter() - t

    def two() -> tuple[float, float]:
        out: list = [None, None]
        barrier = threading.Barrier(3)
        ths = [
            threading.Thread(
                target=run,
                args=(
                    selfsense.PhaseDetector(10_000.0, 1e6, 1000, 1000, 2, "goertzel"),
                    xs[i],
                    out,
                    i,
                    barrier,
                ),
            )
            for i in range(2)
        ]
        for th in ths:
            th.start()
        barrier.wait()
        t, c = time.perf_counter(), time.process_time()
        for th in ths:
            th.join()
        return time.perf_counter() - t, time.process_time() - c

    one(), two()  # warm up (page faults, thread start)
    best1, best_ratio, best_cpu = math.inf, math.inf, 0.0
    deadline = time.monotonic() + 6.0
    while time.monotonic() < deadline:
        best1 = min(best1, one())
        wall, cpu = two()
        best_ratio = min(best_ratio, wall / best1)
        best_cpu = max(best_cpu, cpu / wall)
        if best_ratio < 1.7 or best_cpu > 1.3:
            break
    assert best1 > 0.02
    if not (best_ratio < 1.7 or best_cpu > 1.3) and os.getloadavg()[0] >= cpus():
        pytest.skip(
            f"machine saturated (load {os.getloadavg()[0]:.1f} on {cpus()} cores): "
            f"best 2-thread/1-thread wall ratio {best_ratio:.2f}, CPU/wall {best_cpu:.2f}"
        )
    assert best_ratio < 1.7 or best_cpu > 1.3, (
        f"two threads never ran in parallel: best wall ratio {best_ratio:.2f}x (serial would be 2x), "
        f"best CPU/wall {best_cpu:.2f}"
    )
