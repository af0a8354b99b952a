"""Steady-state tone accuracy of the simulator, exact against integrated tones.

Prints, for each sample rate / tone / substep count, the relative error of the Vm phasor
against the exact AC solution (``sim.ac_solution``): of the network's own Vm (recorded
internals) and of the tone's phasor recovered from 24-bit ADC codes through the chain.
The figures of docs/simulator.md §2 come from this script::

    python docs/scripts/sim_accuracy_table.py
"""

from __future__ import annotations

import numpy as np
from selfsense import demodulate, sim


def errors(
    fs: float, f: float, m: int, exact: bool, ca: float = 470e-12, rp: float = 2e9
) -> tuple[float, float]:
    cfg = sim.SimulationConfig(
        board=sim.Board.seed().replace(fs=fs, f=f), substeps=m, exact_tones=exact
    )
    cfg.board = cfg.board.replace(vm={"adc": {"bits": 24}}, vnet={"adc": {"bits": 24}})
    per = int(round(fs / f))
    run = sim.simulate(cfg, 20 * per / fs, ca=ca, rp=rp, record=True)
    want = sim.ac_solution(cfg.board, f, ca, rp=rp, vnet=12.0)["vm"]
    x = demodulate(run.internals["vm"], f, fs, 20 * per)[0, 0]
    _, vm = sim.phasors_from_codes(run.codes, cfg, f, 10 * per, window="rect")
    return abs(x / want - 1), float(np.max(np.abs(vm[1:] / want - 1)))


def main() -> None:
    print(
        "| fs / f | substeps | exact tones: network | exact tones: ADC codes | integrated: network | integrated: codes |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for fs, f, ms in [(1e6, 10e3, (1, 2, 4)), (40e3, 1e3, (1, 4, 10)), (200e3, 10e3, (1, 2, 4))]:
        for m in ms:
            en, ec = errors(fs, f, m, True)
            In, ic = errors(fs, f, m, False)
            print(
                f"| {fs / 1e3:g} kHz / {f / 1e3:g} kHz | {m} | {en:.1e} | {ec:.1e} | {In:.1e} | {ic:.1e} |"
            )


if __name__ == "__main__":
    main()
