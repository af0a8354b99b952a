"""The sample rate and sensing frequency of a set-up that holds a :class:`~selfsense.board.Board`."""

from __future__ import annotations

from typing import Any


class BoardRates:
    """``fs`` and ``f`` read from the ``board`` attribute (a mixin for the set-up dataclasses)."""

    board: Any

    @property
    def fs(self) -> float:
        """ADC sample rate, Hz (``board.fs``; read-only)."""
        return float(self.board.fs)

    @property
    def f(self) -> float:
        """Sensing sine frequency, Hz (``board.f``; read-only)."""
        return float(self.board.f)
