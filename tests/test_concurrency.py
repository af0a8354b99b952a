"""Concurrency: which streaming objects may be shared between Python
threads, and what happens when they are.

* ``PhaseDetector``, ``Pipeline``, ``PipelineBatch``, ``Pid``, ``LowPass1``, ``Biquad``:
  shareable. Each holds an internal lock; concurrent calls run one after another, each
  whole (no torn window, no lost update), also while a large block runs with the GIL
  released. A thread waiting for the lock waits outside the GIL.
* ``Simulator``: shareable in the same way (internal lock; each ``process`` call runs
  whole, so every block is one contiguous piece of the stream).

Objects used by one thread each give exactly the results of a sequential run.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from selfsense import (
    Biquad,
    CalibrationMap,
    Circuit,
    LowPass1,
    PhaseDetector,
    Pid,
    Supply,
    forward,
    sim,
)
from selfsense._core import Simulator
from selfsense.pipeline import FIELDS, PipelineBatch, build_pipeline

FS, F, N = 1e6, 1e4, 1000
CIRCUIT, SUPPLY = Circuit.authors_board(), Supply.authors_firmware()
THREADS = 4
BIG = 40_000  # frames: above the 32768-sample threshold, the GIL is released
SIZES = [BIG, 1000, 7000, 3, BIG + 1000]  # every block a whole number of windows except 3


def run_threads(target, n: int = THREADS) -> list:
    """Start ``n`` threads on ``target(i)`` behind a barrier; re-raise the first error."""
    out: list = [None] * n
    errors: list = []
    barrier = threading.Barrier(n)

    def wrap(i: int) -> None:
        try:
            barrier.wait()
            out[i] = target(i)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    ths = [threading.Thread(target=wrap, args=(i,)) for i in range(n)]
    for t in ths:
        t.start()
    for t in ths:
        t.join()
    if errors:
        raise errors[0]
    return out


def tone_codes(n: int, ca: float) -> np.ndarray:
    """int16 codes (1 mV) of an actuator of capacitance ``ca``: 10 cycles per 1000 samples."""
    vm = forward(np.array([ca]), CIRCUIT, SUPPLY, F, 12.0).vm[0]
    e = np.exp(2j * np.pi * (np.arange(n) % 100) / 100)
    return np.round(np.stack([12.0 * e.real, (vm * e).real], 1) * 1000).astype(np.int16)


def pipeline():
    p = build_pipeline(
        F,
        FS,
        N,
        circuit=CIRCUIT,
        supply=SUPPLY,
        calibration=CalibrationMap.polynomial([0.0, 1e8]),
        filter_cutoff=50.0,
        pid=dict(kp=4.5e4, ki=9e5, kd=1e3, out_min=0, out_max=6000),
    )
    p.setpoint = 0.02
    return p


def blocks(seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.integers(-20000, 20000, size=(sum(SIZES) * 2, 2), dtype=np.int16)
    cuts = np.cumsum([0] + SIZES * 2)
    return [x[a:b] for a, b in zip(cuts, cuts[1:], strict=False)]


# ---- one object per thread: the sequential results, bit for bit ------------------------


@pytest.mark.parametrize("kind", ["detector", "pipeline"])
def test_per_thread_objects_equal_a_sequential_run(kind):
    mk = (lambda: PhaseDetector(F, FS, N, 250, 2, "iq", "hann")) if kind == "detector" else pipeline
    data = [blocks(i) for i in range(THREADS)]
    sequential = []
    for xs in data:
        o = mk()
        sequential.append(np.concatenate([o.process(x) for x in xs]))
    objs = [mk() for _ in range(THREADS)]
    got = run_threads(lambda i: np.concatenate([objs[i].process(x) for x in data[i]]))
    for g, s in zip(got, sequential, strict=True):
        assert len(g) > 100 and g.tobytes() == s.tobytes()


def test_per_thread_controllers_equal_a_sequential_run():
    ys = [np.sin(np.arange(5000) * 0.01 * (i + 1)) for i in range(THREADS)]

    def work(i: int):
        p, lp, bq = (
            Pid(0.5, 3.0, 0.01, 0.001, out_min=-1, out_max=1),
            LowPass1(20.0, 0.001),
            Biquad.lowpass(50.0, 0.7, 1e3),
        )
        u = [p.step(0.2, y) for y in ys[i][:2500]] + list(
            p.run(0.2, ys[i][2500:], terms=False)["u"]
        )
        return np.asarray(u), lp.process(ys[i]), np.array([bq.step(y) for y in ys[i]])

    sequential = [work(i) for i in range(THREADS)]
    got = run_threads(work)
    for g, s in zip(got, sequential, strict=True):
        assert all(a.tobytes() == b.tobytes() for a, b in zip(g, s, strict=True))


def test_per_thread_simulators_equal_a_sequential_run():
    cfg = sim.seed_board(noise=sim.emco_noise(seed=5)).to_dict()

    def work(i: int):
        s = Simulator(cfg)
        ca = 150e-12 + 50e-12 * i
        return np.concatenate([s.process(n, 0.5, ca)[0] for n in (50_000, 3, 20_000)])

    sequential = [work(i) for i in range(THREADS)]
    got = run_threads(work)
    assert all(g.tobytes() == s.tobytes() for g, s in zip(got, sequential, strict=True))


# ---- one object shared by every thread: calls serialise, each runs whole ---------------


def test_a_shared_detector_runs_every_call_whole():
    """Each thread feeds whole windows of its own tone (amplitude 1000 + 1000 i, phase
    0.3 i); every phasor a thread gets back is its own tone's, so no window mixed two
    threads' samples, and no sample was lost."""
    det = PhaseDetector(F, FS, N)  # hop = N, rectangular: a whole-window block is self-contained
    sizes = [BIG, 1000, 7000, BIG + 1000, 2000]
    e = np.exp(2j * np.pi * (np.arange(max(sizes)) % 100) / 100)
    total = 0

    def work(i: int):
        a = (1000.0 + 1000 * i) * np.exp(0.3j * i)
        x = np.stack([(a * e).real, (0.5 * a * e).real], 1)
        out = [det.process(x[:n]) for _ in range(6) for n in sizes]
        return np.concatenate(out), a

    res = run_threads(work)
    for z, a in res:
        total += len(z)
        assert len(z) == 6 * sum(sizes) // N
        assert np.max(np.abs(z[:, 0] - a)) < 1e-9 * abs(a)
        assert np.max(np.abs(z[:, 1] - 0.5 * a)) < 1e-9 * abs(a)
    assert det.samples_seen == THREADS * 6 * sum(sizes) and det.windows_emitted == total


def test_a_shared_pipeline_runs_every_call_whole():
    """Threads feed one pipeline whole windows of different actuators (150-300 pF): every
    record a thread gets is its actuator's capacitance, and the sample count adds up."""
    pipe = pipeline()
    sizes = [BIG, 1000, 3000, BIG + 2000]

    def work(i: int):
        ca = 150e-12 + 50e-12 * i
        x = tone_codes(max(sizes), ca)
        recs = np.concatenate([pipe.process(x[:n]) for _ in range(5) for n in sizes])
        return recs, ca

    for recs, ca in run_threads(work):
        assert len(recs) == 5 * sum(sizes) // N
        assert np.max(np.abs(recs["ca"] / ca - 1)) < 1e-3
        assert np.all(np.isfinite(recs["command"]))
    assert pipe.samples_seen == THREADS * 5 * sum(sizes)


def test_a_shared_batch_serialises_its_calls():
    """``PipelineBatch.process`` always releases the GIL (rayon): concurrent calls on one
    batch wait for each other instead of failing."""
    batch = PipelineBatch([pipeline(), pipeline()], threads=2)
    x = np.ascontiguousarray(np.stack([tone_codes(20_000, 200e-12), tone_codes(20_000, 300e-12)]))
    out = run_threads(lambda i: [batch.process(x) for _ in range(5)])
    for calls in out:
        for r in calls:
            assert r.shape == (2, 20) and r.dtype.names == FIELDS
            assert (
                np.max(np.abs(r[0]["ca"] / 200e-12 - 1)) < 1e-3
                and np.max(np.abs(r[1]["ca"] / 300e-12 - 1)) < 1e-3
            )
    states = batch.checkpoint()
    single = pipeline()
    single.restore(states[0])
    assert single.samples_seen == THREADS * 5 * 20_000


def test_a_shared_pid_loses_no_update():
    """kp = kd = 0, ki = 1/s, dt = 1 s, error 1: every step adds exactly 1 to the integral,
    in any order; steps and block runs from four threads all count."""
    pid = Pid(0.0, 1.0, 0.0, 1.0)
    lp = LowPass1(1.0, 1.0)
    per = 3000

    def work(i: int):
        for _ in range(per):
            pid.step(1.0, 0.0)
            lp.step(1.0)
        pid.run(1.0, np.zeros(per), terms=False)

    run_threads(work)
    assert pid.integral == THREADS * 2 * per
    assert lp.value == 1.0


def test_readers_see_a_call_before_or_after_never_during():
    """While one thread runs a long GIL-released ``process`` on a shared pipeline, the main
    thread reads ``samples_seen``: it waits for the call (no "Already borrowed" error) and
    sees the count before or after it, never in between."""
    pipe = pipeline()
    x = tone_codes(400_000, 200e-12)
    pipe.process(x[:1000])
    seen: set[int] = set()
    started = threading.Event()

    def worker() -> None:
        started.set()
        for _ in range(5):
            pipe.process(x)

    th = threading.Thread(target=worker)
    th.start()
    started.wait()
    while th.is_alive():
        seen.add(pipe.samples_seen)
    th.join()
    assert seen <= {1000 + k * len(x) for k in range(6)}
    assert pipe.samples_seen == 1000 + 5 * len(x)


@pytest.mark.slow
def test_a_shared_simulator_serialises_whole_blocks():
    """Threads sharing one Simulator (constant inputs, so the stream does not depend on who
    asks): every block a thread gets is one contiguous piece of the sequential stream, the
    pieces tile it without gap or overlap, and a reader during a GIL-released block waits
    instead of failing."""
    cfg = sim.seed_board(noise=sim.emco_noise(seed=2)).to_dict()
    s = Simulator(cfg)
    n, calls = 40_000, 3
    blocks: list[bytes] = []
    lock = threading.Lock()
    errors: list[BaseException] = []

    def worker() -> None:
        try:
            for _ in range(calls):
                b = s.process(n, 0.5, 200e-12)[0].tobytes()
                with lock:
                    blocks.append(b)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=worker) for _ in range(THREADS)]
    for t in threads:
        t.start()
    seen = set()
    while any(t.is_alive() for t in threads):
        seen.add(s.sample_index)
    for t in threads:
        t.join()
    assert not errors, errors[:3]
    total = THREADS * calls
    assert s.sample_index == total * n
    assert seen <= {k * n for k in range(total + 1)}  # never in the middle of a block
    ref = Simulator(cfg)
    pieces = [ref.process(n, 0.5, 200e-12)[0].tobytes() for _ in range(total)]
    assert sorted(blocks) == sorted(pieces)
