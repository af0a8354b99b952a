"""The measurement chain between the sensing network and the ADC, and its de-embedding.

Mirrors the core's ``Chain``/``Adc`` (``crates/selfsense-core/src/chain.rs``): an
instrumentation amplifier across Rm (``gain``), an attenuator (``attenuation``), a
2nd-order low-pass (``cutoff``, ``q``), a level shift (``offset``) and an ADC. At the
sensing frequency the chain multiplies the phasor by :meth:`Chain.response`; a 2nd-order
10 kHz Butterworth shifts a 1 kHz tone by about 8.1 degrees and a 10 kHz tone by 90, so
the chain must be removed (:meth:`Chain.deembed`) before any solve. All arithmetic is done
by the core; this module holds the parameters. SI units: V, Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

import selfsense._core as _core

__all__ = ["Adc", "Chain"]


@dataclass(frozen=True)
class Adc:
    """An ideal ADC: ``bits`` of resolution over ``[v_min, v_max]`` volts.

    Parameters
    ----------
    bits : int
        Resolution, bits (1-32).
    v_min : float
        Voltage of code 0, V.
    v_max : float
        Full-scale voltage (code ``2**bits``), V (``> v_min``).
    fs : float or None, default None
        Sample rate, Hz (informational: used by :mod:`selfsense.design`; the core's ADC
        has no clock).

    Examples
    --------
    >>> Adc(12, 0.0, 2.5).lsb
    0.0006103515625
    """

    bits: int
    v_min: float
    v_max: float
    fs: float | None = None

    @property
    def lsb(self) -> float:
        """Volts per code, V."""
        return (self.v_max - self.v_min) / 2.0**self.bits

    @property
    def max_code(self) -> int:
        """Largest code, ``2**bits - 1``."""
        return 2**self.bits - 1

    @property
    def quantization_sigma(self) -> float:
        """Standard deviation of the quantisation error, ``LSB / sqrt(12)``, V."""
        return self.lsb / math.sqrt(12.0)


@dataclass(frozen=True)
class Chain:
    """Analogue signal conditioning in front of one ADC channel.

    Parameters
    ----------
    gain : float
        Amplifier gain, V/V (``> 0``).
    attenuation : float
        Attenuator ratio, V/V (``> 0``; 0.1 for 10:1).
    cutoff : float
        Low-pass corner frequency, Hz (``> 0``; ``inf`` for no filter).
    q : float
        Low-pass quality factor (``> 0``; Butterworth ``1/sqrt(2)``).
    offset : float
        Level shift added before the ADC, V.
    adc : Adc
        The converter.

    Raises
    ------
    SelfsenseError
        (a ValueError) naming the first bad field (checked by the core).

    Examples
    --------
    >>> c = Chain.seed_board()
    >>> round(-float(np.angle(c.response(1e3), deg=True)), 2)
    8.1
    """

    gain: float
    attenuation: float
    cutoff: float
    q: float
    offset: float
    adc: Adc = field(default_factory=lambda: Adc(12, 0.0, 2.5))

    def __post_init__(self) -> None:
        _core.validate_chain(self._args())

    def _args(self) -> tuple:
        a = self.adc
        return (
            float(self.gain),
            float(self.attenuation),
            float(self.cutoff),
            float(self.q),
            float(self.offset),
            int(a.bits),
            float(a.v_min),
            float(a.v_max),
        )

    # ------------------------------------------------------------------ presets

    @classmethod
    def seed_board(cls) -> Chain:
        """The seed paper's board: INA129, 10:1, 2nd-order Butterworth 10 kHz, +1.25 V, 12-bit 0-2.5 V at 40 kHz.

        The INA129's gain is set by a resistor the paper does not give: ``gain = 1`` is an
        ESTIMATE (it keeps a 24 V p-p sensing signal inside the ADC range after 10:1).
        """
        return cls(
            gain=1.0,
            attenuation=0.1,
            cutoff=10e3,
            q=1 / math.sqrt(2),
            offset=1.25,
            adc=Adc(12, 0.0, 2.5, fs=40e3),
        )

    @classmethod
    def upgrade_1mhz(cls) -> Chain:
        """The seed's proposed upgrade (10 kHz tone, 1 MS/s): a DESIGN CHOICE, not a built board.

        16-bit 0-2.5 V ADC at 1 MS/s, the 2nd-order Butterworth moved to 100 kHz (ten
        times the tone, as the seed's 10 kHz is for its 1 kHz tone: about 8.1 degrees at
        the tone, and still 20 dB down at 316 kHz, below Nyquist 500 kHz), the seed's
        gain (1, estimate), 10:1 attenuation and +1.25 V shift.
        """
        return cls(
            gain=1.0,
            attenuation=0.1,
            cutoff=100e3,
            q=1 / math.sqrt(2),
            offset=1.25,
            adc=Adc(16, 0.0, 2.5, fs=1e6),
        )

    def with_gain(self, gain: float) -> Chain:
        """A copy with another amplifier gain (V/V)."""
        return replace(self, gain=gain)

    # ------------------------------------------------------------------ arithmetic (core)

    def response(self, f: Any) -> Any:
        """Small-signal response from chain input to ADC pin at ``f`` (Hz), complex V/V.

        ``gain * attenuation / (1 - (f/fc)^2 + j (f/fc)/q)``; a float ``f`` gives a complex.
        """
        fa = np.asarray(f, dtype=np.float64)
        out = _core.chain_response(self._args(), np.ascontiguousarray(fa.reshape(-1)))
        return complex(out[0]) if fa.ndim == 0 else out.reshape(fa.shape)

    def deembed(self, phasor_codes: Any, f: float) -> Any:
        """Chain-input phasors (V) behind phasors measured in ADC codes at ``f`` (Hz).

        ``phasor_codes * lsb / response(f)``: removes the ADC scale, the gain, the
        attenuation and the low-pass's magnitude and phase (the level shift has no
        phasor at ``f > 0``).

        Parameters
        ----------
        phasor_codes : complex or array_like of complex
            Detector output in ADC codes (e.g. :class:`~selfsense.PhaseDetector` fed with
            raw codes).
        f : float
            Tone frequency, Hz.

        Returns
        -------
        complex or ndarray of complex128
            Phasors at the chain input, V, shaped like ``phasor_codes``.

        Raises
        ------
        SelfsenseError
            (a ValueError) naming ``phasor_codes`` and the element when a finite phasor's
            chain input is beyond the float64 range (``f`` far above an extreme corner).
            Where the response itself under- or overflows the inverse response is applied
            in extended range, so every representable answer is returned.
        """
        z = np.asarray(phasor_codes, dtype=np.complex128)
        out = _core.chain_deembed(self._args(), np.ascontiguousarray(z.reshape(-1)), float(f))
        return complex(out[0]) if z.ndim == 0 else out.reshape(z.shape)

    def volts(self, codes: Any) -> Any:
        """ADC-pin volts of ADC codes: ``v_min + code * lsb``."""
        c = np.asarray(codes, dtype=np.float64)
        out = _core.adc_volts(self._args(), np.ascontiguousarray(c.reshape(-1)))
        return float(out[0]) if c.ndim == 0 else out.reshape(c.shape)

    def quantize(self, v: Any) -> Any:
        """Ideal ADC codes (rounded to nearest, clipped to ``[0, max_code]``) of ADC-pin volts."""
        a = np.asarray(v, dtype=np.float64)
        out = _core.adc_quantize(self._args(), np.ascontiguousarray(a.reshape(-1)))
        return float(out[0]) if a.ndim == 0 else out.reshape(a.shape)

    def codes_phasor(self, v_in: Any, f: float) -> Any:
        """The phasor in ADC codes that a chain-input phasor ``v_in`` (V) produces at ``f``:
        the inverse of :meth:`deembed` (for synthesis and design)."""
        return np.asarray(v_in) * self.response(float(f)) / self.adc.lsb

    def pin_range(self, amplitude_in: float, f: float) -> tuple[float, float]:
        """Lowest and highest ADC-pin voltage of a tone of ``amplitude_in`` (V, chain input)
        at ``f`` (Hz) around the level shift: ``offset -/+ |response(f)| * amplitude_in``."""
        a = abs(self.response(float(f))) * float(amplitude_in)
        return self.offset - a, self.offset + a
