"""Recordings: round trips, streaming, validation of damaged files, MATLAB import."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from selfsense.io import Recording, RecordingError, RecordingWriter, from_mat, iter_chunks, load


def _example(n=1000):
    rng = np.random.default_rng(0)
    codes = rng.integers(0, 4096, size=(n, 2)).astype(np.int16)
    t = np.arange(n) / 40e3
    ca = 200e-12 + 1e-12 * rng.standard_normal(n)
    return Recording(
        {"codes": codes, "t": t, "ca": ca},
        {"codes": "code", "t": "s", "ca": "F"},
        {"fs": 40e3, "f": 1e3},
    )


@pytest.mark.parametrize("ext", [".npz", ".csv"])
def test_round_trip_keeps_values_dtypes_units_and_meta(tmp_path, ext):
    rec = _example()
    p = rec.save(tmp_path / f"r{ext}", chunk_rows=300)
    back = load(p)
    assert set(back.columns) == {"codes", "t", "ca"}
    assert back["codes"].dtype == np.int16 and back["codes"].shape == (1000, 2)
    np.testing.assert_array_equal(back["codes"], rec["codes"])
    np.testing.assert_array_equal(back["t"], rec["t"])  # %.17g round-trips float64 exactly
    np.testing.assert_array_equal(back["ca"], rec["ca"])
    assert back.units == rec.units
    assert back.meta["fs"] == 40e3 and "software" in back.meta["provenance"]


def test_streaming_write_and_read_in_chunks(tmp_path):
    p = tmp_path / "long.npz"
    spec = {"codes": ("int16", (2,), "code")}
    total = 0
    with RecordingWriter(p, spec, meta={"fs": 1e6}) as w:
        for i in range(20):
            w.write({"codes": np.full((5000, 2), i, dtype=np.int16)})
            total += 5000
    sizes = [len(b["codes"]) for b in iter_chunks(p)]
    assert sizes == [5000] * 20
    assert len(load(p)) == total
    # plain numpy reads it as flat arrays
    with np.load(p) as z:
        assert z["codes"].shape == (total, 2) and z["codes"][3 * 5000, 0] == 3


def test_flat_columns_are_streamed_and_checked(tmp_path, monkeypatch):
    """Close streams the chunks into flat columns (never a whole column in memory: the
    blocks are read back one at a time); a flat column that disagrees with meta.json is
    refused by name."""
    import zipfile

    import selfsense.io.recording as rec_mod

    p = tmp_path / "flat.npz"
    spec = {"x": ("float64", (), "V"), "c": ("int16", (2,), "code")}
    with RecordingWriter(p, spec) as w:
        for i in range(7):
            w.write({"x": np.arange(300.0) + 300 * i, "c": np.full((300, 2), i, np.int16)})
    with np.load(p) as z:
        np.testing.assert_array_equal(z["x"], np.arange(2100.0))
        assert z["c"].dtype == np.int16 and z["c"][-1, 1] == 6
    assert sorted(zipfile.ZipFile(p).namelist()) == ["c.npy", "meta.json", "x.npy"]
    assert [len(b["x"]) for b in iter_chunks(p)] == [300] * 7
    import json

    def with_meta(name, **changes):
        """A copy of the recording whose meta.json has ``changes`` and no block sizes."""
        out = tmp_path / name
        with zipfile.ZipFile(p) as zin, zipfile.ZipFile(out, "w") as zout:
            for n in zin.namelist():
                data = zin.read(n)
                if n == "meta.json":
                    m = json.loads(data)
                    m.pop("chunk_rows")
                    data = json.dumps({**m, **changes}).encode()
                zout.writestr(n, data)
        return out

    # a file without the written block sizes reads in blocks of FLAT_BLOCK_ROWS
    monkeypatch.setattr(rec_mod, "FLAT_BLOCK_ROWS", 1000)
    bare = with_meta("bare.npz")
    assert [len(b["x"]) for b in iter_chunks(bare)] == [1000, 1000, 100]
    np.testing.assert_array_equal(load(bare)["x"], np.arange(2100.0))
    # a column shorter than meta.json says
    bad = with_meta("bad.npz", rows=2200)
    with pytest.raises(RecordingError, match="column 'x'"):
        load(bad)


def test_unclosed_writer_is_reported_as_truncated(tmp_path):
    p = tmp_path / "cut.npz"
    w = RecordingWriter(p, {"x": ("float64", (), "V")})
    w.write({"x": np.ones(10)})
    w._zip.close()  # the process died before close(): no meta.json, and no final name
    assert w.partial == tmp_path / "cut.npz.partial" and not p.exists()
    with pytest.raises(RecordingError, match="truncated"):
        load(w.partial)
    with pytest.raises(FileNotFoundError, match=r"an unfinished cut\.npz\.partial"):
        load(p)
    c = tmp_path / "cut.csv"
    w = RecordingWriter(c, {"x": ("float64", (), "V")})
    w.write({"x": np.ones(10)})
    w._csv.close()
    with pytest.raises(RecordingError, match="truncated"):
        load(w.partial)


def test_inconsistent_files_are_rejected_with_the_reason(tmp_path):
    p = _example().save(tmp_path / "r.npz", chunk_rows=400, flat=False)
    bad = tmp_path / "bad.npz"
    with zipfile.ZipFile(p) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.namelist():
            if item != "ca/000001.npy":
                dst.writestr(item, src.read(item))
    with pytest.raises(RecordingError, match="column 'ca' has 2 chunks, meta.json says 3"):
        load(bad)
    c = tmp_path / "r.csv"
    _example(50).save(c)
    lines = c.read_text().splitlines()
    c.write_text("\n".join(lines[:-5] + lines[-1:]) + "\n")  # rows removed, end line kept
    with pytest.raises(RecordingError, match="46 rows read, the end line says 50"):
        load(c)
    foreign = tmp_path / "x.csv"
    foreign.write_text("a,b\n1,2\n")
    with pytest.raises(RecordingError, match="not a selfsense-recording"):
        load(foreign)


def test_writer_checks_blocks():
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        with RecordingWriter(
            Path(d) / "w.npz", {"a": ("f8", (), "V"), "b": ("i2", (2,), "code")}
        ) as w:
            with pytest.raises(ValueError, match="missing columns"):
                w.write({"a": np.ones(3)})
            with pytest.raises(ValueError, match="unequal lengths"):
                w.write({"a": np.ones(3), "b": np.ones((4, 2))})
            with pytest.raises(ValueError, match=r"block\['b'\]: rows shaped"):
                w.write({"a": np.ones(3), "b": np.ones((3, 3))})
    with pytest.raises(ValueError, match="unsupported extension"):
        RecordingWriter("x.h5", {"a": ("f8", (), "V")})


def test_matlab_import(tmp_path):
    from scipy.io import savemat

    p = tmp_path / "exp.mat"
    savemat(
        p, {"vm": np.arange(100.0)[None, :], "vnet": np.ones((100, 1)), "note": "hello", "fs": 40e3}
    )
    rec = from_mat(p, units={"vm": "V", "vnet": "V"}, meta={"fs": 40e3})
    assert set(rec.columns) == {"vm", "vnet"}
    assert rec["vm"].shape == (100,) and rec["vm"][-1] == 99.0
    assert rec.meta["fs"] == 40e3
    with pytest.raises(RecordingError, match="no numeric variable"):
        from_mat(p, columns=["nope"])


@pytest.mark.parametrize(
    "args, match",
    [
        ((None,), "columns: expected a mapping"),
        (("codes",), "columns: expected a mapping"),
        (({"a": np.zeros(3)}, ["V"]), "units: expected a mapping"),
        (({"a": np.zeros(3)}, {}, "fs=1"), "meta: expected a mapping"),
        (({1: np.zeros(3)},), "names must be strings"),
    ],
)
def test_a_recording_of_the_wrong_types_names_the_argument(args, match):
    from selfsense.errors import ParameterTypeError

    with pytest.raises(ParameterTypeError, match=match):
        Recording(*args)


def test_a_recording_takes_none_for_units_and_meta():
    r = Recording({"a": np.zeros(3)}, None, None)
    assert r.units == {} and r.meta == {}
