"""The measurement chain between the sensing network and the ADC, and its de-embedding.

:class:`Chain` and :class:`Adc` are the Rust core's types (``selfsense._core``): an
instrumentation amplifier across Rm (``gain``), an attenuator (``attenuation``), a
2nd-order low-pass (``cutoff``, ``q``), a level shift (``offset``) and an ADC. At the
sensing frequency the chain multiplies the phasor by :meth:`Chain.response`; a 2nd-order
10 kHz Butterworth shifts a 1 kHz tone by about 8.1 degrees and a 10 kHz tone by 90, so
the chain must be removed (:meth:`Chain.deembed`) before any solve. A board's two chains
are :attr:`selfsense.Board.vnet` and :attr:`selfsense.Board.vm`. SI units: V, Hz.
"""

from __future__ import annotations

from selfsense._core import Adc, Chain

__all__ = ["Adc", "Chain"]
