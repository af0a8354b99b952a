"""Pure-Python reference of the measurement chain (``crates/selfsense-core/src/chain.rs``).

``response(f) = gain * attenuation / (1 - (f/fc)^2 + j (f/fc)/q)`` (1 for ``fc = inf``);
``deembed(x, f) = x * lsb / response(f)``; ``lsb = (v_max - v_min) / 2^bits``;
``quantize(v) = clip(floor((v - v_min) * (2^bits / (v_max - v_min)) + 1/2), 0, 2^bits - 1)``;
``volts(code) = v_min + code * lsb``.
"""

from __future__ import annotations

import math

__all__ = ["deembed", "lsb", "quantize", "response", "volts"]


def lsb(bits: int, v_min: float, v_max: float) -> float:
    """Volts per code."""
    return (v_max - v_min) / 2.0**bits


def response(f: float, gain: float, attenuation: float, cutoff: float, q: float) -> complex:
    """Chain input to ADC pin at ``f`` Hz, V/V."""
    if math.isinf(cutoff):
        h = 1 + 0j
    else:
        u = f / cutoff
        h = 1 / complex(1 - u * u, u / q)
    return h * (gain * attenuation)


def deembed(
    x: complex,
    f: float,
    gain: float,
    attenuation: float,
    cutoff: float,
    q: float,
    bits: int,
    v_min: float,
    v_max: float,
) -> complex:
    """Chain-input phasor (V) behind a phasor ``x`` in ADC codes."""
    return x * lsb(bits, v_min, v_max) / response(f, gain, attenuation, cutoff, q)


def quantize(v: float, bits: int, v_min: float, v_max: float) -> float:
    """Ideal ADC code of pin voltage ``v``."""
    c = math.floor((v - v_min) * (2.0**bits / (v_max - v_min)) + 0.5)
    return float(min(max(c, 0), 2**bits - 1))


def volts(code: float, bits: int, v_min: float, v_max: float) -> float:
    """Pin voltage of ``code``."""
    return v_min + code * lsb(bits, v_min, v_max)
