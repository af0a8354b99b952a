"""One default window for every entry point: the API's pipeline, its detector helpers and
the command line give the same numbers as when DEFAULT_WINDOW is named."""

from __future__ import annotations

import numpy as np
from selfsense import sim
from selfsense.board import DEFAULT_WINDOW, resolve
from selfsense.demod import board_phasors, demodulate
from selfsense.pipeline import build_pipeline, records


def test_every_entry_point_defaults_to_the_one_window(tmp_path, capsys):
    b = resolve("seed")
    codes = np.ascontiguousarray(sim.simulate(sim.seed_board(), 0.05, ca=470e-12).codes)
    named = board_phasors(codes, b, window=DEFAULT_WINDOW)
    for a, w in zip(board_phasors(codes, b), named, strict=True):
        np.testing.assert_array_equal(a, w)
    x = codes.astype(np.float64)
    np.testing.assert_array_equal(
        demodulate(x, b.f, b.fs, 400), demodulate(x, b.f, b.fs, 400, window=DEFAULT_WINDOW)
    )
    ca = records(build_pipeline(board=b).process(codes))["ca"]
    ca_named = records(build_pipeline(board=b, window=DEFAULT_WINDOW).process(codes))["ca"]
    np.testing.assert_array_equal(ca, ca_named)
    assert not np.array_equal(
        ca, records(build_pipeline(board=b, window="rect").process(codes))["ca"]
    )
    # the command line: the same numbers as the API's default
    from selfsense.cli import main
    from selfsense.io import Recording, load

    src = Recording({"codes": codes}, {"codes": "code"}, {"board": b.to_dict()}).save(
        tmp_path / "codes.npz"
    )
    assert main(["estimate", str(src), "-o", str(tmp_path / "ca.npz"), "--quiet"]) == 0
    np.testing.assert_array_equal(load(tmp_path / "ca.npz")["ca"], ca)
