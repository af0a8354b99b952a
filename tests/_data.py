"""Where the authors' real recordings are: ``$SELFSENSE_DATA``, else ``shared/data`` beside
the repository (they are not in it; tests that need them skip without them)."""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA_ROOT = Path(os.environ.get("SELFSENSE_DATA", REPO.parent / "shared" / "data"))
