"""Reproduce the substep tables of ``docs/simulator.md``: the RMS Vm error of a replayed
EMCO C80 2 kV record per substep count (against a far finer run), the measurement behind
``sim.run.DRIVE_ERROR_CONSTANT`` (a replayed 20 V, 2 kHz line at 40 kHz), and the
simulator's rate on the C80 replay.

Usage: ``python docs/scripts/sim_substeps_table.py [DATA]`` (DATA: the shared recordings,
default ``$SELFSENSE_DATA`` or ``shared/data`` beside the repository; a few seconds).
The ngspice figures of the same page come from ``python -m pytest
tests/test_sim_ngspice.py -s``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
from selfsense import sim

REPO = Path(__file__).resolve().parents[2]


def rms_error(got: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((got - ref) ** 2) / np.mean(ref**2)))


def vm(cfg, command, seconds: float) -> np.ndarray:
    run = sim.simulate(cfg, seconds, ca=200e-12, command=command, record=True)
    return run.internals["vm"]


def main(argv: list[str]) -> int:
    data = (
        Path(argv[0])
        if argv
        else Path(os.environ.get("SELFSENSE_DATA", REPO.parent / "shared" / "data"))
    )
    cmd = sim.ripple_replay(data / "psu-ripple" / "C80_Ripple_2kV.lvm") + 2000.0
    print("| board | substeps | RMS error |\n| --- | --- | --- |")
    rates = []
    for make, name, counts, fine in (
        (sim.upgrade_board, "upgrade (1 MHz)", (1, 8), 256),
        (sim.seed_board, "seed (40 kHz)", (32, 64, 178), 1024),
    ):
        auto = sim.substeps_for(make(), cmd)
        ref = vm(make(substeps=fine), cmd, 0.01)
        skip = ref.size // 10
        for m in (*counts, auto):
            t0 = time.perf_counter()
            got = vm(make(substeps=m), cmd, 0.01)
            rate = got.size / (time.perf_counter() - t0)
            label = f"{m} (automatic)" if m == auto else str(m)
            err = rms_error(got[skip:], ref[skip:])
            print(f"| {name} | {label} | {err:.1e} |")
            if m == auto:
                rates.append(f"{name}, {m} substeps: {rate:,.0f} samples/s")
    print("\nrate on the replay: " + "; ".join(rates))
    # the drive's error constant: a 20 V, 2 kHz line replayed at 40 kHz, clamp off
    cfg = sim.seed_board()
    board = cfg.board.replace(clamp={"v": float("inf")})
    x = 20.0 * np.cos(2 * np.pi * 2e3 * np.arange(400) / 400e3)
    w = sim.waveforms.from_samples(x, 400e3) + 1000.0
    ref = vm(sim.seed_board(substeps=256, board=board), w, 0.02)[80:]
    errs = [
        rms_error(vm(sim.seed_board(substeps=m, board=board), w, 0.02)[80:], ref)
        for m in (1, 2, 4, 8)
    ]
    print(
        "\n20 V, 2 kHz line at 40 kHz, 1 / 2 / 4 / 8 substeps: "
        + " / ".join(f"{e:.1e}" for e in errs)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
