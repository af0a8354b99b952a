"""The command line and the recording files never lose or fake data: bad flags, bad
scenario keys and damaged or hostile input files are refused with one line on stderr
naming the flag, key, file, column or row (exit 2, no traceback); a command that fails or
is interrupted leaves its outputs byte for byte as they were; long runs are refused when
their output cannot be stored; a live run prints its summary however it ends."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import selfsense
from _pty import run_serial
from selfsense.cli import main
from selfsense.errors import AllocationError
from selfsense.io import Recording, RecordingError, RecordingWriter, load

#: The package the tests import, for the subprocesses (the same PYTHONPATH).
PYTHONPATH = str(Path(selfsense.__file__).resolve().parents[1])


def _cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """Run ``selfsense`` in-process: exit code, stdout, stderr (argparse exits too)."""
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = int(e.code or 0)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _recording(path: Path, rows: int = 800) -> Path:
    rng = np.random.default_rng(1)
    codes = rng.integers(1000, 3000, size=(rows, 2)).astype(np.int32)
    return Recording({"codes": codes}, {"codes": "code"}, {"fs": 40e3, "f": 1e3}).save(
        path, chunk_rows=400
    )


def _npz(path: Path, members: dict[str, bytes], deflate: bool = False) -> Path:
    kind = zipfile.ZIP_DEFLATED if deflate else zipfile.ZIP_STORED
    with zipfile.ZipFile(path, "w", compression=kind) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def _meta(rows: int, chunks: int = 1, **extra) -> bytes:
    m = {
        "format": "selfsense-recording",
        "version": 1,
        "rows": rows,
        "chunks": chunks,
        "columns": {"codes": {"dtype": "<i4", "shape": [2], "unit": "code"}},
        "meta": {"fs": 40e3, "f": 1e3},
    }
    m.update(extra)
    return json.dumps({k: v for k, v in m.items() if v is not None}).encode()


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def _codes_csv(path: Path, bad: str, row: int = 3) -> Path:
    """A CSV recording whose ``codes[1]`` field of data row ``row`` reads ``bad``."""
    _recording(path.with_suffix(".csv"), rows=8)
    lines = path.with_suffix(".csv").read_text().splitlines()
    fields = lines[3 + row].split(",")
    fields[1] = bad
    lines[3 + row] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def files(tmp_path: Path) -> dict[str, str]:
    """Good, damaged and hostile input files, and output paths, by name."""
    good = _recording(tmp_path / "good.npz")
    raw = good.read_bytes()
    f = {"good": good, "lvm": tmp_path / "run.lvm", "dir": tmp_path / "folder.npz"}
    f["lvm"].write_text("LabVIEW Measurement\n")
    f["dir"].mkdir()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "empty.npz").write_bytes(b"")
    (tmp_path / "noise.npz").write_bytes(np.random.default_rng(0).bytes(5000))
    one = _npy(np.zeros((2, 2), np.int32))
    # a chunk header claiming 2**40 rows (8.8 TB) over 16 bytes of data
    huge = one.replace(b"(2, 2)", b"(1099511627776, 2)")
    _npz(tmp_path / "huge_chunk.npz", {"codes/000000.npy": huge, "meta.json": _meta(2**40)})
    _npz(tmp_path / "no_columns.npz", {"meta.json": _meta(0, 0, columns=None)})
    _npz(tmp_path / "bad_json.npz", {"meta.json": b"{not json"})
    _npz(tmp_path / "object.npz", {"codes/000000.npy": one, "meta.json": _meta(2)})
    obj = json.loads(_meta(2))
    obj["columns"]["codes"]["dtype"] = "|O"
    _npz(tmp_path / "object.npz", {"codes/000000.npy": one, "meta.json": json.dumps(obj).encode()})
    # a deflated chunk whose compressed bytes are damaged: zlib fails mid-stream
    big = _npy(np.arange(4000, dtype=np.int32).reshape(2000, 2))
    z = bytearray(
        _npz(
            tmp_path / "z.npz", {"codes/000000.npy": big, "meta.json": _meta(2000)}, True
        ).read_bytes()
    )
    at = z.find(b"codes/000000.npy") + 40
    z[at : at + 64] = bytes(64)
    (tmp_path / "zlib.npz").write_bytes(bytes(z))
    for name, value in (("nan", "nan"), ("big", "1e10"), ("frac", "1.5")):
        _codes_csv(tmp_path / f"{name}.csv", value)
    (tmp_path / "ref.csv").write_text("0,0.001\n1,nan\n")
    (tmp_path / "seeed.toml").write_text('board = "seeed"\nduration = 0.01\n')
    (tmp_path / "noise_no.toml").write_text('noise = "no"\nduration = 0.01\n')
    (tmp_path / "seed_frac.toml").write_text("seed = 1.7\nduration = 0.01\n")
    (tmp_path / "square.toml").write_text('hv = "square"\n')
    (tmp_path / "colour.toml").write_text('colour = "red"\n')
    (tmp_path / "text_duration.toml").write_text('duration = "4"\n')
    (tmp_path / "broken.toml").write_text("duration = \n")
    out = {k: str(v) for k, v in f.items()}
    out["tmp"] = str(tmp_path)
    return out


def _p(tmp: str, name: str) -> str:
    return str(Path(tmp) / name)


#: (argv with {name} placeholders for files in tmp_path, texts the one line must contain)
PROBES = [
    # estimate: flags that were silently replaced or raised a bare exception
    ("estimate {good} --fs inf", ["--fs", "finite"]),
    ("estimate {good} --fs nan", ["--fs", "finite"]),
    ("estimate {good} --fs 0", ["--fs", "> 0"]),
    ("estimate {good} --f 0", ["--f", "> 0"]),
    ("estimate {good} --window-length 0", ["--window-length", ">= 1"]),
    ("estimate {good} --window-length -5", ["--window-length", ">= 1"]),
    ("estimate {good} --window-length 1.5", ["--window-length", "integer"]),
    ("estimate {good} --hop -1", ["--hop", ">= 1"]),
    ("estimate {good} --fs 1e300", ["--fs", "<= 1e+100"]),
    ("estimate {good} --fs 1e50", ["--fs", "--f", "ten-cycle window of 1e+48 samples"]),
    ("estimate {good} --baud 0", ["--baud", ">= 1"]),
    ("estimate --serial /dev/null --max-seconds 1", ["--serial /dev/null"]),
    ("estimate {good} --max-seconds -1", ["--max-seconds", "> 0"]),
    # estimate: inputs that are not recordings, damaged or hostile
    ("estimate /dev/null", ["/dev/null", "unsupported format", ".npz or .csv"]),
    ("estimate {lvm}", ["run.lvm", "unsupported format '.lvm'", ".npz or .csv"]),
    ("estimate {dir}", ["folder.npz", "directory"]),
    ("estimate {tmp}/missing.npz", ["missing.npz", "No such file"]),
    ("estimate {tmp}/trunc.npz", ["trunc.npz", "damaged or truncated"]),
    ("estimate {tmp}/empty.npz", ["empty.npz", "damaged or truncated"]),
    ("estimate {tmp}/noise.npz", ["noise.npz", "damaged or truncated"]),
    ("estimate {tmp}/zlib.npz", ["zlib.npz", "chunk 0 of column 'codes'"]),
    ("estimate {tmp}/huge_chunk.npz", ["huge_chunk.npz", "1099511627776", "8.8 TB"]),
    ("estimate {tmp}/no_columns.npz", ["no_columns.npz", "'columns'"]),
    ("estimate {tmp}/bad_json.npz", ["bad_json.npz", "meta.json"]),
    ("estimate {tmp}/object.npz", ["object.npz", "'|O'", "numeric"]),
    ("estimate {tmp}/nan.csv", ["nan.csv", "column 'codes'[1]", "row 3 (line 7)", "nan"]),
    ("estimate {tmp}/big.csv", ["big.csv", "column 'codes'[1]", "row 3", "10000000000"]),
    ("estimate {tmp}/frac.csv", ["frac.csv", "column 'codes'[1]", "row 3", "1.5"]),
    ("estimate {good} -o {tmp}/out.lvm", ["-o", "out.lvm", ".npz, .csv"]),
    ("estimate {good} -o {tmp}/nowhere/out.npz", ["-o", "does not exist"]),
    ("estimate {good} --plot {tmp}/ca.gif", ["--plot", "ca.gif", ".png"]),
    ("estimate {good} --calibration {tmp}/none.json", ["none.json", "No such file"]),
    # simulate: flags and scenario keys
    ("simulate --capacitance -1 -o {tmp}/s.npz", ["--capacitance", "> 0"]),
    ("simulate --seed -1 -o {tmp}/s.npz", ["--seed", ">= 0"]),
    ("simulate --seed 1.7 -o {tmp}/s.npz", ["--seed", "integer"]),
    ("simulate --duration -1 -o {tmp}/s.npz", ["--duration", "> 0"]),
    ("simulate --duration inf -o {tmp}/s.npz", ["--duration", "finite"]),
    ("simulate --duration 1e-9 -o {tmp}/s.npz", ["--duration", "shorter than one sample"]),
    ("simulate --duration 1e12 -o {tmp}/s.npz", ["--duration", "640 PB", "on disk", "free"]),
    ("simulate --hv-frequency 0 -o {tmp}/s.npz", ["--hv-frequency", "> 0"]),
    ("simulate --load-g -1 -o {tmp}/s.npz", ["--load-g", ">= 0"]),
    ("simulate --hv-offset 1e300 -o {tmp}/s.npz", ["--hv-offset", "<= 1e+100"]),
    ("simulate --board seeed -o {tmp}/s.npz", ["--board", "seeed", "upgrade"]),
    ("simulate -o {tmp}/s.txt", ["-o", "s.txt", ".npz, .csv"]),
    ("simulate --scenario {tmp}/seeed.toml -o {tmp}/s.npz", ["seeed.toml: board", "upgrade"]),
    ("simulate --scenario {tmp}/noise_no.toml -o {tmp}/s.npz", ["noise", "true or false"]),
    ("simulate --scenario {tmp}/seed_frac.toml -o {tmp}/s.npz", ["seed", "integer", "1.7"]),
    ("simulate --scenario {tmp}/square.toml -o {tmp}/s.npz", ["hv = 'square'", "'sine'"]),
    ("simulate --scenario {tmp}/colour.toml -o {tmp}/s.npz", ["unknown keys ['colour']", "seed"]),
    ("simulate --scenario {tmp}/text_duration.toml -o {tmp}/s.npz", ["duration", "number"]),
    ("simulate --scenario {tmp}/broken.toml -o {tmp}/s.npz", ["broken.toml", "TOML"]),
    ("simulate --scenario {tmp}/none.toml -o {tmp}/s.npz", ["none.toml", "No such file"]),
    # the other commands
    ("bench --seconds -1", ["--seconds", "> 0"]),
    ("bench --seconds nan", ["--seconds", "finite"]),
    ("bench --json {tmp}/nowhere/b.json", ["--json", "does not exist"]),
    ("calibrate {tmp}/a.csv {tmp}/b.csv --json {tmp}/nowhere/c.json", ["--json", "nowhere"]),
    ("control --duration -3", ["--duration", "> 0"]),
    ("control --calibration-duration 0", ["--calibration-duration", "> 0"]),
    ("control --reference {tmp}/ref.csv", ["--reference", "ref.csv", "line 2", "finite"]),
    ("control --plot {tmp}/c.bmp", ["--plot", "c.bmp"]),
    ("design --window-length -5", ["--window-length", ">= 1"]),
    ("design --f inf", ["--f", "finite"]),
    ("design --noise 1e300", ["--noise", "<= 1e+100"]),
    ("design --ca-min 1e-9 --ca-max 1e-10", ["--ca-min", "--ca-max"]),
    ("demo --seed -1", ["--seed", ">= 0"]),
    ("demo --figure {tmp}/d.gif", ["--figure", "d.gif"]),
]


@pytest.mark.parametrize(("argv", "expected"), PROBES, ids=[p[0].split(" {")[0] for p in PROBES])
def test_bad_flags_keys_and_files_are_one_line_naming_them_exit_2(argv, expected, files, capsys):
    args = [a.format(**files) for a in argv.split()]
    rc, out, err = _cli(args, capsys)
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"selfsense {args[0]}: error: "), lines[0]
    for text in expected:
        assert text in lines[0], (text, lines[0])
    assert not (Path(files["tmp"]) / "s.npz").exists()


def test_the_probes_give_no_traceback_in_a_real_process(files):
    # the same mapping holds for the installed command (a fresh interpreter)
    for argv in ("estimate {tmp}/zlib.npz", "estimate /dev/null", "bench --seconds -1"):
        args = [a.format(**files) for a in argv.split()]
        r = _run(args)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "Traceback" not in r.stderr


def _run(args: list[str], **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": PYTHONPATH}
    return subprocess.run(
        [sys.executable, "-m", "selfsense.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        **kw,
    )


# ---------------------------------------------------------------- outputs untouched

FAILING = [
    "simulate --capacitance -1 -o {out}",
    "simulate --seed -1 -o {out}",
    "simulate --duration -1 -o {out}",
    "simulate --duration 1e12 -o {out}",
    "simulate --board seeed -o {out}",
    "simulate --scenario {tmp}/noise_no.toml -o {out}",
    "simulate --duration 0.01 --transducer capacitor -o {out} --plot {tmp}/nowhere/p.png",
    "estimate {tmp}/trunc.npz -o {out}",
    "estimate {tmp}/nan.csv -o {out}",
    "estimate {good} --fs 0 -o {out}",
    "estimate {good} -o {out} --plot {tmp}/x.gif",
    "estimate {good} -o {out} --json {tmp}/nowhere/r.json",
]


@pytest.mark.parametrize("argv", FAILING)
def test_a_failing_command_leaves_the_existing_output_byte_identical(argv, files, capsys):
    out = Path(files["tmp"]) / "existing.npz"
    _recording(out, rows=123)
    before = out.read_bytes()
    args = [a.format(out=out, **files) for a in argv.split()]
    rc, _, err = _cli(args, capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert out.read_bytes() == before
    assert sorted(p.name for p in out.parent.iterdir() if p.name.startswith(".")) == []
    assert not out.with_name("existing.npz.partial").exists()


def test_a_simulation_failing_mid_stream_keeps_the_old_file_and_a_truncated_partial(
    tmp_path, capsys, monkeypatch
):
    import selfsense.sim as sim

    real = sim.stream

    def failing(*a, **kw):
        for i, block in enumerate(real(*a, **kw)):
            if i == 2:
                raise ValueError("ca: simulated failure in block 2")
            yield block

    monkeypatch.setattr(sim, "stream", failing)
    out = _recording(tmp_path / "sim.npz", rows=50)
    before = out.read_bytes()
    argv = ["simulate", "--transducer", "capacitor", "--duration", "10", "-o", str(out)]
    rc, _, err = _cli(argv, capsys)
    assert rc == 2 and "simulated failure in block 2" in err
    assert out.read_bytes() == before and len(load(out)) == 50
    partial = tmp_path / "sim.npz.partial"
    with pytest.raises(RecordingError, match=r"truncated recording: its writer stopped .* 131072"):
        load(partial)
    kept = load(partial, partial=True)
    assert len(kept) == 2 * 65536 and kept.meta["incomplete"].startswith("ValueError")
    assert kept["codes"].shape == (131072, 2) and np.all(kept["ca_true"] == 200e-12)


def test_an_estimate_failing_after_its_work_leaves_the_output_untouched(files, capsys, monkeypatch):
    import selfsense.cli.estimate as est

    out = Path(files["tmp"]) / "ca.npz"
    out.write_bytes(b"an older result")

    def no_space(cols, path):
        raise OSError(28, "No space left on device", path)

    monkeypatch.setattr(est, "_plot", no_space)
    argv = ["estimate", files["good"], "-o", str(out), "--plot", str(out) + ".png"]
    rc, _, err = _cli(argv, capsys)
    assert rc == 2 and "No space left on device" in err
    assert out.read_bytes() == b"an older result"
    assert sorted(p.name for p in out.parent.iterdir() if p.name.startswith("ca")) == ["ca.npz"]


@pytest.mark.parametrize(
    ("sig", "code", "word"), [("SIGINT", 130, "interrupted"), ("SIGTERM", 143, "terminated")]
)
def test_a_signal_midway_leaves_the_old_file_and_a_detectably_truncated_partial(
    tmp_path, sig, code, word
):
    out = _recording(tmp_path / "sim.npz", rows=77)
    before = out.read_bytes()
    partial = tmp_path / "sim.npz.partial"
    env = {**os.environ, "PYTHONPATH": PYTHONPATH}
    argv = ["simulate", "--transducer", "capacitor", "--duration", "300", "-o", str(out)]
    p = subprocess.Popen(
        [sys.executable, "-m", "selfsense.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    t0 = time.monotonic()
    while not (partial.exists() and partial.stat().st_size > 2_000_000):
        assert p.poll() is None and time.monotonic() - t0 < 60
        time.sleep(0.02)
    p.send_signal(getattr(signal, sig))
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == code, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr
    assert lines[0].startswith(f"selfsense simulate: {word}") and "sim.npz.partial" in lines[0]
    assert out.read_bytes() == before  # the old recording, byte for byte
    with pytest.raises(RecordingError, match="truncated"):
        load(partial)
    kept = load(partial, partial=True)
    assert 0 < len(kept) < 300 * 40_000 and len(kept) % 65536 == 0
    assert kept.meta["fs"] == 40e3


# ---------------------------------------------------------------- the writer and files


def test_a_writer_stopped_early_keeps_its_rows_marked_incomplete(tmp_path):
    for ext in (".npz", ".csv"):
        p = tmp_path / f"r{ext}"
        with pytest.raises(KeyboardInterrupt):
            with RecordingWriter(p, {"x": ("float64", (), "V")}, meta={"fs": 1.0}) as w:
                w.write({"x": np.arange(5.0)})
                raise KeyboardInterrupt
        assert not p.exists()
        with pytest.raises(FileNotFoundError, match=f"an unfinished r\\{ext}\\.partial"):
            load(p)
        with pytest.raises(RecordingError, match="stopped \\(KeyboardInterrupt\\) after 5 rows"):
            load(w.partial)
        back = load(w.partial, partial=True)
        np.testing.assert_array_equal(back["x"], np.arange(5.0))
        assert back.meta["incomplete"] == "KeyboardInterrupt"
    # stopped before any row: nothing is left behind
    with pytest.raises(RuntimeError):
        with RecordingWriter(tmp_path / "e.npz", {"x": ("float64", (), "V")}):
            raise RuntimeError("early")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv.partial", "r.npz.partial"]


def test_save_replaces_a_file_only_with_a_complete_one(tmp_path, monkeypatch):
    p = _recording(tmp_path / "r.npz", rows=10)
    before = p.read_bytes()
    real, calls = zipfile.ZipFile.writestr, []

    def disk_full(self, name, data, *a, **kw):
        calls.append(name)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real(self, name, data, *a, **kw)

    monkeypatch.setattr(zipfile.ZipFile, "writestr", disk_full)
    with pytest.raises(OSError, match="No space left"):
        Recording({"x": np.ones(10)}).save(p, chunk_rows=3)
    assert p.read_bytes() == before and sorted(x.name for x in tmp_path.iterdir()) == ["r.npz"]


def test_the_writer_refuses_values_an_integer_column_cannot_hold(tmp_path):
    with RecordingWriter(tmp_path / "c.npz", {"codes": ("int16", (2,), "code")}) as w:
        for bad, what in ((np.nan, "nan"), (1.5, "1.5"), (40000.0, "40000.0")):
            block = np.zeros((4, 2))
            block[2, 1] = bad
            with pytest.raises(RecordingError, match=rf"block\['codes'\]\[1\]: row 2 holds {what}"):
                w.write({"codes": block})
        w.write({"codes": np.full((4, 2), 7.0)})  # exact values are taken
    assert load(tmp_path / "c.npz")["codes"].tolist() == [[7, 7]] * 4


def test_a_recording_larger_than_memory_is_refused_before_it_is_read(tmp_path):
    one = _npy(np.zeros((2, 2), np.int32))
    p = _npz(tmp_path / "m.npz", {"codes/000000.npy": one, "meta.json": _meta(2**40)})
    with pytest.raises(AllocationError, match=r"reading its 1099511627776 rows needs 8.8 TB"):
        load(p)


def test_atomic_text_writes_follow_links_keep_modes_and_leave_nothing_on_failure(tmp_path):
    from selfsense._files import open_replacing, write_text

    real = tmp_path / "real.json"
    real.write_text("old")
    os.chmod(real, 0o640)
    link = tmp_path / "link.json"
    link.symlink_to(real)
    write_text(link, "new")
    assert link.is_symlink() and real.read_text() == "new"
    assert real.stat().st_mode & 0o777 == 0o640
    with pytest.raises(RuntimeError):
        with open_replacing(real) as fh:
            fh.write("half")
            raise RuntimeError("stop")
    assert real.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "real.json"]
    write_text("/dev/null", "a device is written in place, never replaced")
    assert Path("/dev/null").is_char_device()


def test_json_output_is_atomic_and_stdout_json_stays_clean(tmp_path, capsys):
    target = tmp_path / "r.json"
    rc, out, _ = _cli(
        [
            "simulate",
            "--transducer",
            "capacitor",
            "--duration",
            "0.02",
            "-o",
            str(tmp_path / "s.csv"),
            "--json",
            "-",
        ],
        capsys,
    )
    assert rc == 0 and json.loads(out)["samples"] == 800
    rc, _, _ = _cli(["design", "--quiet", "--json", str(target)], capsys)
    assert rc == 0 and json.loads(target.read_text())["board"]["preset"] == "seed"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "s.csv"]


def test_a_duration_whose_recording_does_not_fit_is_refused_naming_both_sizes(
    tmp_path, capsys, monkeypatch
):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 10**6, 10**6))
    argv = [
        "simulate",
        "--transducer",
        "capacitor",
        "--duration",
        "2",
        "-o",
        str(tmp_path / "s.npz"),
    ]
    rc, _, err = _cli(argv, capsys)
    # 2 s at 40 kHz = 80 000 samples of 16 bytes = 1.28 MB against 1 MB free
    assert rc == 2 and "1.28 MB" in err and "1 MB (1e+06 bytes) is free" in err
    assert not list(tmp_path.iterdir())
    rc, _, err = _cli([*argv[:-2], "-o", str(tmp_path / "s.csv")], capsys)
    assert rc == 2 and "3.84 MB" in err  # CSV: 48 bytes a sample


def test_scenario_values_of_the_right_type_are_taken(tmp_path, capsys):
    scen = tmp_path / "ok.toml"
    scen.write_text(
        'transducer = "capacitor"\ncapacitance = 1e-10\nduration = 1\nseed = 3\n'
        "noise = false\nload_g = 0\n"
    )
    rc, _, err = _cli(
        [
            "simulate",
            "--scenario",
            str(scen),
            "--duration",
            "0.01",
            "-o",
            str(tmp_path / "s.npz"),
            "--quiet",
        ],
        capsys,
    )
    assert rc == 0, err
    sc = load(tmp_path / "s.npz").meta["scenario"]
    assert sc["duration"] == 0.01 and sc["seed"] == 3 and sc["noise"] is False
    assert sc["load_g"] == 0.0 and isinstance(sc["load_g"], float)


# ---------------------------------------------------------------- live runs


def _live(stream: bytes, argv: list[str], capsys) -> tuple[int, str, str]:
    rc = run_serial(stream, argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_a_live_run_ending_on_a_three_channel_frame_prints_its_summary(tmp_path, capsys):
    pytest.importorskip("serial")
    from selfsense import sim
    from selfsense.io.board import encode_frame

    codes = np.ascontiguousarray(sim.simulate(sim.seed_board(), 0.05, ca=470e-12).codes)
    codes = codes.astype(np.int16)
    stream = b"".join(encode_frame(i, codes[i * 400 : (i + 1) * 400]) for i in range(5))
    stream += encode_frame(5, np.zeros((400, 3), np.int16))
    out = tmp_path / "live.npz"
    argv = ["--board", "seed", "--window-length", "400", "--window", "rect", "-o", str(out)]
    rc, stdout, err = _live(stream, [*argv, "--json", "-"], capsys)
    assert rc == 0, err
    assert "frame 5: 3 channels, the board has 2: skipped" in err
    summary = json.loads(stdout)  # with --json - stdout is the JSON alone
    assert summary["windows"] == 5 and summary["frames"] == 6 and summary["frames_skipped"] == 1
    got = load(out)
    assert len(got) == 5 and got.units["ca"] == "F"
    np.testing.assert_allclose(got["ca"][1:], 470e-12, rtol=1e-3)
    np.testing.assert_allclose(got["t"], (np.arange(5) * 400 + 199.5) / 40e3)


def _with_terminal_stderr(args: list[str]) -> tuple[int, str, str]:
    """Run ``selfsense`` with stderr on a pseudo-terminal (where progress is shown) and
    stdout on a pipe: exit code, stdout, what the terminal received."""
    master, slave = os.openpty()
    got = bytearray()

    def drain():
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:
                return
            if not chunk:
                return
            got.extend(chunk)

    reader = threading.Thread(target=drain)
    reader.start()
    env = {**os.environ, "PYTHONPATH": PYTHONPATH, "COLUMNS": "120", "TERM": "xterm"}
    try:
        p = subprocess.run(
            [sys.executable, "-m", "selfsense.cli", *args],
            stdout=subprocess.PIPE,
            stderr=slave,
            text=True,
            env=env,
            timeout=120,
        )
    finally:
        os.close(slave)
        reader.join(timeout=10)
        os.close(master)
    return p.returncode, p.stdout, got.decode("utf-8", "replace")


def test_long_simulations_show_progress_on_stderr_only_and_not_when_quiet(tmp_path):
    argv = ["simulate", "--transducer", "capacitor", "--duration", "6", "--no-noise"]
    rc, out, term = _with_terminal_stderr([*argv, "-o", str(tmp_path / "a.npz"), "--json", "-"])
    assert rc == 0, term
    assert json.loads(out)["samples"] == 240_000  # stdout holds the JSON alone
    assert "simulating" in term and "| samples |" in term  # the bar and the table, on stderr
    rc, out, term = _with_terminal_stderr([*argv, "-o", str(tmp_path / "b.npz"), "--quiet"])
    assert rc == 0 and out == "" and "simulating" not in term and term.strip() == ""


def _small_recording_bytes(ext: str, tmp: Path) -> bytes:
    rng = np.random.default_rng(2)
    rec = Recording(
        {"codes": rng.integers(0, 4096, (60, 2)).astype(np.int16), "ca": rng.random(60)},
        {"codes": "code", "ca": "F"},
        {"fs": 40e3},
    )
    return rec.save(tmp / f"src{ext}", chunk_rows=25).read_bytes()


@pytest.mark.parametrize("ext", [".npz", ".csv"])
def test_any_damaged_recording_is_read_exactly_or_refused_as_a_recording_error(tmp_path, ext):
    # NPZ: any truncation and any flipped bytes (the zip CRCs cover the data); CSV (plain
    # text, no checksum): any truncation
    from hypothesis import given, settings
    from hypothesis import strategies as st

    good = _small_recording_bytes(ext, tmp_path)
    original = load(tmp_path / f"src{ext}")
    target = tmp_path / f"damaged{ext}"
    flips = st.lists(st.tuples(st.integers(0, len(good) - 1), st.integers(1, 255)), max_size=4)

    @settings(max_examples=200, deadline=None)
    @given(cut=st.integers(0, len(good)), flips=flips if ext == ".npz" else st.just([]))
    def check(cut, flips):
        data = bytearray(good)
        for at, x in flips:
            data[at] ^= x
        target.write_bytes(bytes(data[:cut]))
        try:
            back = load(target)
        except (RecordingError, AllocationError) as e:
            assert str(target) in str(e)
            return
        # read without error: the original rows (the damage hit no data, e.g. a zip
        # header field the reader does not use, or only the final newline was cut)
        for k, v in original.columns.items():
            np.testing.assert_array_equal(back[k], v)

    check()
