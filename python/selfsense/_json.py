"""JSON in its standard form: no NaN or infinity literals."""

from __future__ import annotations

import math
from typing import Any


def plain(v: Any) -> Any:
    """``v`` with NaN as ``None`` and infinities as the strings ``"inf"``/``"-inf"``
    (recursively through dicts, lists and tuples), so ``json.dumps(..., allow_nan=False)``
    takes it; :meth:`selfsense.Board.from_dict` reads the strings back."""
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v
