"""The simulator's corners: band-limited replay, the automatic substep count for a
replayed drive, array Ca in the round trip, output sizes refused by name, interruption
and progress of long runs."""

from __future__ import annotations

import _thread
import threading

import numpy as np
import pytest
from _data import DATA_ROOT
from selfsense import sim
from selfsense.errors import AllocationError, ParameterError, ShapeError

RIPPLE_DIR = DATA_ROOT / "psu-ripple"
FS = 40e3
LINE = 70.15e3  # a supply line above the sample rate: folds to 9.85 kHz at 40 kHz
REC_RATE = 400e3


def line_recording(amplitude: float = 5.0, seconds: float = 0.1) -> sim.waveforms.Waveform:
    """A 70.15 kHz line sampled as the C80 recordings are (400 kS/s, 100 ms, periodic:
    7015 whole cycles)."""
    t = np.arange(int(REC_RATE * seconds)) / REC_RATE
    return sim.waveforms.from_samples(amplitude * np.cos(2 * np.pi * LINE * t), REC_RATE)


def test_band_limited_replay_is_exact_on_the_substep_grid_and_between():
    w = line_recording()
    g = w.grid(-3, 1 / (32 * FS), 5000)
    t = (-3 + np.arange(5000)) / (32 * FS)
    assert np.max(np.abs(g - 5 * np.cos(2 * np.pi * LINE * t))) < 1e-9
    # off the grid (windowed sinc): within 1e-3 of the line's amplitude
    tt = np.random.default_rng(1).uniform(0, 0.1, 2000)
    assert np.max(np.abs(w(tt) - 5 * np.cos(2 * np.pi * LINE * tt))) < 5e-3
    assert w.bandwidth == pytest.approx(LINE, rel=1e-3)
    # sums keep the band-limited grid and the bandwidth
    s = w + 100.0
    assert np.allclose(s.grid(0, 1 / (32 * FS), 100), w.grid(0, 1 / (32 * FS), 100) + 100.0)
    assert s.bandwidth == w.bandwidth


def test_from_samples_refuses_bad_records_by_name():
    with pytest.raises(ShapeError, match="values: from_samples needs a 1-D record"):
        sim.waveforms.from_samples(np.zeros(1), 1e3)
    with pytest.raises(ParameterError, match=r"values: sample 2 is not finite"):
        sim.waveforms.from_samples(np.array([0.0, 1.0, np.nan]), 1e3)
    with pytest.raises(ParameterError, match="rate must be > 0 Hz"):
        sim.waveforms.from_samples(np.zeros(4), 0.0)


def spur(codes: np.ndarray, f: float, fs: float) -> float:
    """Amplitude (codes) of the Vm channel's component at ``f`` (Hann window)."""
    x = codes[:, 1].astype(float)
    x = x - x.mean()
    w = np.hanning(x.size)
    k = np.arange(x.size)
    return float(2 * abs(np.sum(w * x * np.exp(-2j * np.pi * f / fs * k))) / w.sum())


def test_replayed_line_above_the_sample_rate_leaves_no_alias_beside_the_sensing_band():
    # The drive alone (generator off): a 70.15 kHz, 5 V line on the supply. The network
    # passes it to Vm (≈ Ca/(Ca + Ct) of it), the chain's 10 kHz low-pass attenuates it by
    # |H(70 kHz)| ≈ 1/49 before the ADC folds it to 9.85 kHz. Sampling the drive at the
    # ADC instants instead puts a 9.85 kHz drive into the network, which the chain passes
    # at |H(9.85 kHz)| ≈ 0.7: 30x more.
    cfg = sim.seed_board(amplitude=0.0)
    cfg.board = cfg.board.replace(
        clamp={"v": float("inf")}, vm={"adc": {"bits": 24}}, vnet={"adc": {"bits": 24}}
    )
    w = line_recording() + 1000.0
    assert sim.substeps_for(cfg, w) == 99  # run as 4 × 25 at 160 kHz, every 4th sample kept
    run = sim.simulate(cfg, 0.05, ca=200e-12, command=w)
    lsb = 2.5 / 2**24  # V at the ADC per code
    alias = 2 * FS - LINE
    got = spur(run.codes, alias, FS) * lsb
    # expected: the AC solution of the HV path at 70.15 kHz through the chain
    vm_line = 5 * abs(hv_transfer(cfg.board, LINE, 200e-12))
    chain = cfg.board.vm
    expected = vm_line * abs(chain.response(LINE))
    aliased = 5 * abs(hv_transfer(cfg.board, alias, 200e-12)) * abs(chain.response(alias))
    print(
        f"9.85 kHz: {got:.3e} V, expected {expected:.3e} V, drive sampled at 40 kHz {aliased:.3e} V"
    )
    assert got == pytest.approx(expected, rel=0.02)
    assert got < aliased / 20


def hv_transfer(board: sim.Board, f: float, ca: float) -> complex:
    """Vm per volt of HV at ``f`` (generator off): the network's exact phasor solution,
    written out (Rm ∥ Ct from j to ground, Rs + Ca to o, o to the source through
    Rpp ∥ (Rps + Cf) ∥ r_source)."""
    c, s = board.circuit, board.supply
    w = 2j * np.pi * f
    z_sup = 1 / (1 / s.rpp + 1 / (s.rps + 1 / (w * s.cf)) + 1 / s.r_source)
    z_j = 1 / (1 / c.rm + w * c.ct)
    z_a = c.rs + 1 / (w * ca)
    vj = z_j / (z_j + z_a + z_sup)  # per volt of the source
    return -vj


def test_round_trip_takes_an_array_ca():
    cfg = sim.seed_board()
    n = 4000
    ca = 200e-12 * (1 + 0.2 * np.sin(2 * np.pi * np.arange(n) / n))
    r = sim.round_trip(cfg, n / cfg.fs, ca=ca, window_length=400)
    assert r.ca_true.shape == (10,)
    centre = (np.arange(10) * 400 + 199.5).astype(float)
    assert np.allclose(r.ca_true, np.interp(centre, np.arange(n), ca))
    assert np.max(np.abs(r.relative_error)) < 5e-3


def test_process_refuses_an_output_larger_than_memory_by_size():
    s = sim.Simulator(sim.seed_board().to_dict())
    with pytest.raises(
        AllocationError,
        match=r"n: the output of 3600000000 samples needs 28800000000 bytes.*blocks",
    ):
        s.process(3_600_000_000, 0.0, 200e-12)
    assert s.sample_index == 0
    codes, _ = s.process(10, 0.0, 200e-12)  # still usable
    assert codes.shape == (10, 2)


def test_simulate_refuses_a_duration_whose_output_cannot_be_stored():
    with pytest.raises(
        AllocationError,
        match=r"duration: 1000000000.0 s .* 40000000000000 samples, whose output needs 640000000000000 bytes.*sim.stream",
    ):
        sim.simulate(sim.seed_board(), 1e9, ca=200e-12)
    for bad in (-1.0, float("nan"), float("inf"), 0.0):
        with pytest.raises(ParameterError, match="duration"):
            sim.simulate(sim.seed_board(), bad, ca=200e-12)


def test_process_command_length_is_checked_by_name():
    s = sim.Simulator(sim.seed_board(substeps=4).to_dict())
    with pytest.raises(
        ShapeError,
        match=r"command: expected a number, 10 values \(one per sample\) or 40 \(one per substep, 4 substeps\), got 7",
    ):
        s.process(10, np.zeros(7), 200e-12)
    codes, _ = s.process(10, np.zeros(40), 200e-12)
    assert codes.shape == (10, 2)


@pytest.mark.slow
def test_a_long_process_call_is_interrupted_and_leaves_the_simulator_as_it_was():
    s = sim.Simulator(sim.seed_board(substeps=8).to_dict())
    s.settle(0.0, 200e-12)
    before = s.state
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            s.process(200_000_000, 0.0, 200e-12)  # ≈ 30 s uninterrupted
    finally:
        timer.cancel()
    assert s.sample_index == 0
    assert s.state == before


def test_stream_calls_the_progress_callback_after_every_block():
    seen = []
    blocks = list(
        sim.stream(
            sim.seed_board(),
            10_000,
            ca=200e-12,
            block=4096,
            progress=lambda d, n: seen.append((d, n)),
        )
    )
    assert len(blocks) == 3
    assert seen == [(4096, 10_000), (8192, 10_000), (10_000, 10_000)]
    run = sim.simulate(sim.seed_board(), 0.1, ca=200e-12, progress=True)  # the bar runs
    assert run.codes.shape == (4000, 2)


def test_substeps_follow_a_replayed_drive_and_the_clamp():
    cfg = sim.seed_board()
    assert sim.substeps_for(cfg, 0.0) == cfg.resolved_substeps == 1
    assert sim.substeps_for(cfg, sim.waveforms.sine(100, 5)) == 1  # smooth: no bandwidth
    slow = sim.waveforms.from_samples(np.cos(2 * np.pi * 2e3 * np.arange(400) / 400e3), 400e3)
    # ceil(2π·2 kHz/40 kHz·sqrt(DRIVE_ERROR_CONSTANT/DRIVE_TOLERANCE))
    assert sim.substeps_for(cfg, slow) == 3
    # a slow drive whose swing reaches the clamp: at least CLAMP_SUBSTEPS
    assert sim.substeps_for(cfg, 20.0 * slow) == sim.run.CLAMP_SUBSTEPS
    assert sim.substeps_for(sim.seed_board(substeps=2), slow) == 2  # explicit wins


@pytest.mark.skipif(not RIPPLE_DIR.is_dir(), reason=f"ripple recordings not found at {RIPPLE_DIR}")
@pytest.mark.slow
def test_automatic_substeps_keep_a_replayed_c80_within_half_a_percent():
    # The EMCO C80 at 2 kV (its 137 kHz switching line and the record's noise up to
    # 200 kHz; the junction reaches the clamp): RMS Vm error against a far finer run.
    # Measured: on the upgrade board (1 MHz) 2.3e-2 with one substep, 2.1e-4 with the
    # automatic 12; on the seed board (40 kHz) 1.9e-2 with 32, 3.6e-4 with the automatic
    # 256 (run as 8 × 32 at 320 kHz).
    cmd = sim.ripple_replay(RIPPLE_DIR / "C80_Ripple_2kV.lvm") + 2000.0
    for make, auto_expected, coarse, fine in (
        (sim.upgrade_board, 12, 1, 256),
        (sim.seed_board, 256, 32, 1024),
    ):
        auto = sim.substeps_for(make(), cmd)
        assert auto == auto_expected
        runs = {
            m: sim.simulate(make(substeps=m), 0.01, ca=200e-12, command=cmd, record=True)
            for m in (coarse, auto, fine)
        }
        skip = runs[fine].t.size // 10
        ref = runs[fine].internals["vm"][skip:]
        assert np.max(np.abs(runs[fine].internals["vj"])) > 13.0  # the clamp conducts

        err = {
            m: float(np.sqrt(np.mean((r.internals["vm"][skip:] - ref) ** 2) / np.mean(ref**2)))
            for m, r in runs.items()
        }

        print(
            f"{make.__name__}: {coarse} substeps {err[coarse]:.2e}, automatic {auto} {err[auto]:.2e}"
        )
        assert err[auto] < 5e-3
        assert err[coarse] > 1e-2


def test_more_than_32_substeps_run_at_a_multiple_of_the_rate_with_the_same_inputs():
    # 64 substeps (2 × 32 at 80 kHz) against 32: per-sample arrays, callables and
    # constants give the same run within the integrator's error, and the blocks' cut
    # does not matter.
    n = 2000
    k = np.arange(n)
    ca = 200e-12 * (1 + 0.3 * np.sin(2 * np.pi * k / 800))
    cmd = 500 + 200 * np.sin(2 * np.pi * k / 400)
    fn = sim.waveforms.sine(200, FS / 400, offset=500, phase=0.0)
    runs = {}
    for m in (32, 64):
        cfg = sim.seed_board(substeps=m)
        a = sim.simulate(cfg, n / FS, ca=ca, command=cmd, record=True)
        b = sim.simulate(cfg, n / FS, ca=ca, command=fn, record=True, block=333)
        runs[m] = (a, b)
    for i in (0, 1):
        v32, v64 = runs[32][i].internals["vm"], runs[64][i].internals["vm"]
        assert np.sqrt(np.mean((v64 - v32) ** 2) / np.mean(v32**2)) < 1e-5
        assert np.array_equal(runs[64][i].internals["ca"], ca)
    # an array and the callable of the same (linear between samples) values agree
    va, vb = runs[64][0].internals["vhv"], runs[64][1].internals["vhv"]
    assert np.allclose(va, vb, atol=1e-9 * 700)


def test_a_long_stream_is_interrupted_between_blocks_and_closes_its_progress():
    done = []
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            for _ in sim.stream(
                sim.upgrade_board(),
                10**10,  # ≈ 3 hours at 1 MHz
                ca=200e-12,
                progress=lambda d, n: done.append(d),
            ):
                pass
    finally:
        timer.cancel()
    assert 0 < len(done) and done[-1] < 10**10


def test_automatic_substeps_keep_a_replayed_line_within_half_a_percent():
    # a 2 kHz line of 5 V and 20 V replayed at 40 kHz (clamp off): the automatic 3
    # substeps against 256. Measured: 1.0e-3 and 2.4e-3.
    cfg = sim.seed_board()
    cfg.board = cfg.board.replace(clamp={"v": float("inf")})
    for amp in (5.0, 20.0):
        x = amp * np.cos(2 * np.pi * 2e3 * np.arange(400) / 400e3)
        w = sim.waveforms.from_samples(x, 400e3) + 1000.0
        assert sim.substeps_for(cfg, w) == 3
        ref = sim.simulate(
            sim.seed_board(substeps=256, board=cfg.board), 0.02, ca=200e-12, command=w, record=True
        ).internals["vm"][80:]
        got = sim.simulate(cfg, 0.02, ca=200e-12, command=w, record=True).internals["vm"][80:]
        err = float(np.sqrt(np.mean((got - ref) ** 2) / np.mean(ref**2)))
        print(f"{amp} V line at 2 kHz, automatic substeps: {err:.2e}")
        assert err < 5e-3
