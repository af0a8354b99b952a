"""INTERIM stand-in for the solver engineer's ``selfsense.circuit`` / ``selfsense.solve``.

Same names and signatures as theirs (``Circuit``, ``Supply``, ``forward``,
``solve_capacitance(..., full=True)``), numpy only. Deleted when branch ``solve`` lands
its Python layer; nothing else may import it except through ``selfsense._network``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Circuit:
    rm: float
    ct: float
    rs: float = 0.0
    rp: float | None = None

    @property
    def rp_or_inf(self) -> float:
        return math.inf if self.rp is None else self.rp

    @classmethod
    def authors_board(cls, rs: float = 1.0, rp: float | None = None) -> "Circuit":
        return cls(rm=31.1e3, ct=220e-12, rs=rs, rp=rp)


@dataclass(frozen=True)
class Supply:
    rps: float
    rpp: float
    cf: float

    @classmethod
    def authors_firmware(cls) -> "Supply":
        return cls(rps=70.7, rpp=6.4e9, cf=3000e-12)


def _zsup(s: Supply, w: float) -> complex:
    zs = s.rps + 1 / (1j * w * s.cf)
    return zs if math.isinf(s.rpp) else zs * s.rpp / (zs + s.rpp)


def forward(ca: Any, circuit: Circuit, supply: Supply, f: float, vnet: complex = 1.0) -> Any:
    w = 2 * math.pi * f
    ca = np.asarray(ca, dtype=float)
    g = 0.0 if circuit.rp is None else 1 / circuit.rp
    zt = circuit.rs + 1 / (g + 1j * w * ca)
    y = 1j * w * circuit.ct + 1 / (zt + _zsup(supply, w))
    vj = vnet / (1 + circuit.rm * y)
    vm = vnet - vj
    return SimpleNamespace(vm=vm, vj=vj)


def solve_capacitance(vnet: Any, vm: Any, circuit: Circuit, supply: Supply, f: float,
                      method: str = "phasor", full: bool = False) -> Any:
    w = 2 * math.pi * f
    vnet = np.asarray(vnet, dtype=complex)
    vm = np.asarray(vm, dtype=complex)
    ia = vm / circuit.rm - 1j * w * circuit.ct * (vnet - vm)
    zt = (vnet - vm) / ia - _zsup(supply, w)
    ca = -1 / (w * zt.imag)
    rs = zt.real
    bad = ~(ca > 0)
    ca = np.where(bad, np.nan, ca)
    rs = np.where(bad, np.nan, rs)
    return SimpleNamespace(ca=ca, rs=rs, status=bad.astype(np.uint8)) if full else ca
