"""``selfsense estimate --serial`` on the authors' firmware text, through a pseudo-terminal
at 115200 baud: each layout detected or named, recorded with -o, plotted with --plot, the
JSON alone on stdout, a silent board said as such, a killed run leaving a truncated
partial that load detects."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _pty import run_serial
from selfsense.errors import SelfsenseError
from selfsense.io import load
from selfsense.solve import forward

serial = pytest.importorskip("serial")

ROOT = Path(__file__).resolve().parents[1]


def _run(stream: bytes, argv: list[str], capsys, step: int = 64):
    """``estimate --serial`` at 115200 baud on a pty fed with ``stream`` in small writes
    (such a board sends about 11 kB/s): exit code, stdout, stderr."""
    rc = run_serial(stream, ["--baud", "115200", *argv], step=step)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


CA_PF = 200.0 + 30.0 * np.sin(np.linspace(0, 6, 60))


def test_capacitance_per_line_is_detected_recorded_and_plotted(tmp_path, capsys):
    lines = [
        "Teensy DFT v4 ready",
        *[f"{v:.3f}" for v in CA_PF[:30]],
        "x?!",
        *[f"{v:.3f}" for v in CA_PF[30:]],
    ]
    stream = "\r\n".join(lines).encode() + b"\r\n"
    out, fig = tmp_path / "live.npz", tmp_path / "live.png"
    rc, stdout, err = _run(stream, ["-o", str(out), "--plot", str(fig), "--json", "-"], capsys)
    assert rc == 0, err
    summary = json.loads(stdout)  # the JSON alone
    assert summary["format"] == "capacitance" and summary["windows"] == 60
    assert summary["malformed"] == 2 and summary["readings"] == 60
    assert "Teensy DFT v4 ready" in summary["malformed_examples"][0]
    assert "# format: line text, capacitance in pF (one number per line)" in err
    assert "# t_s\tca_F\tstatus_code" in err
    rec = load(out)
    assert rec.units["ca"] == "F" and rec.meta["format"] == "capacitance"
    np.testing.assert_allclose(rec["ca"], np.round(CA_PF, 3) * 1e-12, rtol=1e-12)
    assert np.all(np.diff(rec["t"]) >= 0) and rec["t"][-1] < 30  # host time stamps, s
    assert np.all(rec["status"] == 0)
    assert fig.stat().st_size > 10_000


def test_displacement_per_line_in_mm_is_metres(tmp_path, capsys):
    stream = "".join(f"{v / 20:.4f}\n" for v in CA_PF).encode()
    out, fig = tmp_path / "x.csv", tmp_path / "x.png"
    argv = ["--format", "displacement", "-o", str(out), "--plot", str(fig)]
    rc, stdout, err = _run(stream, argv, capsys)
    assert rc == 0, err
    assert stdout.startswith("# t_s\tx_m")
    assert fig.stat().st_size > 5_000  # a drawn figure (an empty one is about 2 kB)
    rec = load(out)
    np.testing.assert_allclose(rec["x"], np.round(CA_PF / 20, 4) * 1e-3, rtol=1e-12)


def test_phasor_columns_are_solved_on_the_board(tmp_path, capsys):
    from selfsense.board import resolve

    b = resolve("firmware_v4_collect")
    cas = 250e-12 + 40e-12 * np.sin(np.linspace(0, 3, 25))
    rows = []
    for ca in cas:
        vm = complex(forward(ca, b.circuit, b.supply, b.f, 3.3).vm)
        rows.append(f"{math.degrees(np.angle(vm)):.7f}\t{abs(vm):.9f}\t3.300000")
    stream = ("\n".join(rows) + "\n").encode()
    out, fig = tmp_path / "p.npz", tmp_path / "p.png"
    argv = ["--board", "firmware_v4_collect", "-o", str(out), "--plot", str(fig), "--json", "-"]
    rc, stdout, err = _run(stream, argv, capsys)
    assert rc == 0, err
    assert fig.stat().st_size > 10_000
    assert json.loads(stdout)["layout"] == "phasor"
    assert "phasor columns" in err
    rec = load(out)
    assert np.all(rec["status"] == 0)
    np.testing.assert_allclose(rec["ca"], cas, rtol=1e-5)


def test_partial_lines_and_mixed_line_ends_over_the_pty(capsys):
    body = b"".join(
        f"{v:.2f}".encode() + [b"\r\n", b"\n", b"\r"][i % 3] for i, v in enumerate(CA_PF)
    )
    rc, stdout, err = _run(
        body + b"233.5", ["--format", "capacitance", "--json", "-"], capsys, step=7
    )
    assert rc == 0, err
    s = json.loads(stdout)
    assert s["windows"] == 61 and s["malformed"] == 0  # the unterminated last line counts


def test_a_silent_board_is_said_with_the_time_waited(capsys):
    rc, stdout, err = _run(b"", ["--wait", "0.6", "--json", "-"], capsys)
    assert rc == 1
    s = json.loads(stdout)
    assert s["windows"] == 0 and 0.5 < s["waited_s"] < 3.0
    assert "no bytes from" in err and "(--wait 0.6)" in err


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
@pytest.mark.slow
def test_a_killed_run_leaves_a_partial_that_load_detects(tmp_path, suffix):
    """SIGKILL while recording (no chance to clean up): no final file; the .partial is
    refused by load as truncated. A CSV's rows written so far (flushed every half second)
    read back with partial=True; a zip archive killed before its directory is written
    cannot be read, and says so. (Ctrl-C is the normal end of a live run: the recording is
    then complete.)"""
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    out = tmp_path / f"live{suffix}"
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT / "python") + os.pathsep + os.environ.get("PYTHONPATH", ""),
    }
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "selfsense.cli",
            "estimate",
            "--serial",
            os.ttyname(slave),
            "-o",
            str(out),
            "--quiet",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(1.5)  # interpreter start, port open
        deadline = time.monotonic() + 20
        partial = Path(str(out) + ".partial")
        i = 0
        flushed = None
        while time.monotonic() < deadline:  # keep sending: a quiet board ends the run
            os.write(master, f"{200 + i % 7}.5\n".encode())
            i += 1
            time.sleep(0.005)
            if flushed is None and i > 400 and partial.exists() and partial.stat().st_size > 2000:
                flushed = time.monotonic()
            if flushed is not None and time.monotonic() - flushed > 0.8:  # one more flush
                break
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        os.close(master)
        os.close(slave)
    assert not out.exists()
    with pytest.raises(SelfsenseError, match="(?i)truncat|incomplete"):
        load(partial)
    if suffix == ".npz":
        with pytest.raises(SelfsenseError, match="truncated zip"):
            load(partial, partial=True)
        return
    got = load(partial, partial=True)
    assert 0 < len(got) <= i
    assert set(np.round(got["ca"] * 1e12 - 0.5)) <= {float(200 + k) for k in range(7)}


def test_a_duplicated_frame_and_a_board_reset_are_reported_as_such(tmp_path, capsys):
    """Over the pty: a frame sent twice is dropped and counted, a board reset (the
    sequence back to 0) restarts the detector; neither is 2**32 - 1 lost frames."""
    from selfsense import sim
    from selfsense.io.board import encode_frame

    codes = np.ascontiguousarray(sim.simulate(sim.seed_board(), 0.08, ca=470e-12).codes)
    codes = codes.astype(np.int16)
    blocks = [codes[i * 400 : (i + 1) * 400] for i in range(8)]
    seqs = [0, 1, 2, 2, 3, 0, 1, 2]  # a duplicate of 2, then a reset
    frames = [
        blocks[0],
        blocks[1],
        blocks[2],
        blocks[2],
        blocks[3],
        blocks[4],
        blocks[5],
        blocks[6],
    ]
    stream = b"".join(encode_frame(s, b) for s, b in zip(seqs, frames, strict=True))
    out, fig = tmp_path / "f.npz", tmp_path / "f.png"
    argv = ["--board", "seed", "--window-length", "400", "--window", "rect", "--json", "-"]
    argv += ["-o", str(out), "--plot", str(fig)]
    rc, stdout, err = _run(stream, argv, capsys, step=512)
    assert rc == 0, err
    assert fig.stat().st_size > 10_000 and len(load(out)) == 7
    s = json.loads(stdout)
    assert s["format"] == "frames" and s["frames"] == 7
    assert s["duplicates"] == 1 and s["restarts"] == 1 and s["frames_lost"] == 0
    assert s["windows"] == 7
    assert "received twice" in err and "sequence restarted: frame 0 after 3" in err


def _estimate_frames(n: int) -> tuple[bytes, np.ndarray]:
    """Frames of a board's own estimates, one window each: (Ca F, command V) float32."""
    from selfsense.io.board import encode_frame

    values = np.stack([CA_PF[:n] * 1e-12, np.linspace(0, 3000, n)], 1).astype(np.float32)
    return b"".join(encode_frame(i, values[i : i + 1]) for i in range(n)), values


def test_frames_of_a_boards_own_estimates_are_its_ca_and_command(tmp_path, capsys):
    """float32 frames are what a board running the pipeline itself sends (the firmware):
    read as its Ca and command, not put through the pipeline as if they were codes; a
    frame of codes among them is skipped and said."""
    from selfsense.io.board import encode_frame

    stream, values = _estimate_frames(12)
    codes = encode_frame(12, np.zeros((400, 2), np.int16))
    out = tmp_path / "v.npz"
    argv = ["--board", "seed", "--json", "-", "-o", str(out)]
    rc, stdout, err = _run(stream + codes, argv, capsys, step=256)
    assert rc == 0, err
    rec = load(out)
    assert list(rec.columns) == ["t", "ca", "command", "status"]
    np.testing.assert_array_equal(rec["ca"], values[:, 0].astype(np.float64))
    np.testing.assert_array_equal(rec["command"], values[:, 1].astype(np.float64))
    assert list(rec["status"]) == [0] * 12
    # window times of the board's settings (seed: 40 kHz, 400-sample windows)
    np.testing.assert_allclose(np.diff(rec["t"]), 0.01, rtol=1e-12)
    s = json.loads(stdout)
    assert s["format"] == "frames" and s["windows"] == 12
    assert "frame 12: codes of 2 channels after frames of values: skipped" in err
    assert "the board's own estimates" in err


def test_a_socket_url_is_read_and_the_peer_closing_ends_the_run(tmp_path, capsys):
    """``--serial socket://host:port`` (a serial-to-network bridge, an emulated board's
    UART): read like a port, and the other end closing the connection ends the run with
    its summary and the recording, as a board unplugged does."""
    import socket
    import threading

    from selfsense.cli import main

    stream, values = _estimate_frames(8)
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]

    def serve():
        conn, _ = server.accept()
        with conn:
            for i in range(0, len(stream), 100):
                conn.sendall(stream[i : i + 100])
                time.sleep(0.01)

    t = threading.Thread(target=serve)
    t.start()
    out = tmp_path / "s.npz"
    try:
        rc = main(
            ["estimate", "--serial", f"socket://127.0.0.1:{port}", "--board", "seed"]
            + ["--json", "-", "-o", str(out), "--max-seconds", "30"]
        )
    finally:
        t.join()
        server.close()
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    s = json.loads(cap.out)
    assert s["windows"] == 8 and s["stopped"].startswith("disconnected")
    np.testing.assert_array_equal(load(out)["ca"], values[:, 0].astype(np.float64))
