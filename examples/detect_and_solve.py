"""Demodulate two simulated ADC channels and solve for the transducer's capacitance.

Run: ``python examples/detect_and_solve.py``
"""

import numpy as np
from selfsense import Circuit, PhaseDetector, Supply, forward, solve_capacitance

fs, f, n_win = 40e3, 1e3, 400  # the seed board: 40 kHz ADC, 1 kHz sine, 10-cycle windows
circuit, supply = Circuit.authors_board(), Supply.authors_firmware()
ca_true = np.linspace(100e-12, 1000e-12, 20)  # one capacitance per window, F
vm = forward(ca_true, circuit, supply, f, 12.0).vm  # steady-state phasor across Rm, V

t = np.arange(len(ca_true) * n_win)
e = np.exp(2j * np.pi * f * t / fs)
rng = np.random.default_rng(0)
x = np.stack([12.0 * e.real, (np.repeat(vm, n_win) * e).real], axis=1) + rng.normal(
    0, 1e-3, (len(t), 2)
)

ph = PhaseDetector(f, fs, n_win).process(x)  # (20, 2) phasors: Vnet, Vm
ca = solve_capacitance(ph[:, 0], ph[:, 1], circuit, supply, f)
for c0, c in zip(ca_true[::5], np.asarray(ca)[::5], strict=True):
    print(f"true {c0 * 1e12:7.1f} pF   estimated {c * 1e12:7.2f} pF")
