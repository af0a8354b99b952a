"""Align the authors' board and laser recordings and fit a calibration (needs the data
folder ``../shared/data/emco-c80`` next to the repository).

Run: ``python examples/calibrate_real_data.py [DATA_DIR]``
"""

import sys
from pathlib import Path

from selfsense import align, load_emco_c80, select_model
from selfsense.align import pair

data = (
    Path(sys.argv[1])
    if len(sys.argv) > 1
    else Path(__file__).resolve().parents[1].parent / "shared" / "data" / "emco-c80"
)
if not data.is_dir():
    sys.exit(f"no data at {data}")
cap, las = load_emco_c80(data, "137g")
al = align(cap, las)  # bounded lag search; refuses when ambiguous
p = pair(cap, las, al)
# the board's DFT output is in arbitrary units; point maps only (the C export has no state)
best = select_model(p.x, p.y, ("poly2", "exponential", "monotone"), input_unit="arbitrary").best
print(f"lag {al.lag:.3f} s, sign {al.sign:+d}, {len(p.x)} points, best form {best.form}")
print(best.to_c_header("hasel_cal")[:400])
