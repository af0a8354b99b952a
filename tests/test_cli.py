"""The command line end to end: help, exit codes, one-line errors, demo, estimate from a
recording and live from a board over a pseudo-terminal, bench."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from _pty import run_serial
from selfsense import Adc, Board, Chain, forward
from selfsense.board import as_json
from selfsense.cli import COMMANDS, main
from selfsense.io import Recording, load

#: A board whose channels are 1 mV codes of the network voltages (no gain, no filter, a
#: 16-bit ADC centred on 0 V), so that synthetic codes are easy to write.
_MV = Chain(1.0, 1.0, np.inf, 0.7071, 0.0, Adc(16, -32.768, 32.768))
MV_BOARD = Board.seed().replace(vnet=_MV, vm=_MV)
CIRCUIT, SUPPLY = MV_BOARD.circuit, MV_BOARD.supply


def _codes(ca, fs=40e3, f=1e3, n=400):
    vm = forward(np.asarray(ca), CIRCUIT, SUPPLY, f, 12.0).vm
    t = np.arange(len(ca) * n)
    e = np.exp(2j * np.pi * f * t / fs)
    x = np.stack([12.0 * e.real, (np.repeat(vm, n) * e).real], axis=1)
    return np.round(x * 1000).astype(np.int16)  # 1 mV codes on both channels


@pytest.mark.parametrize("cmd", sorted(COMMANDS))
def test_every_command_has_help(cmd, capsys):
    with pytest.raises(SystemExit) as e:
        main([cmd, "--help"])
    assert e.value.code == 0
    assert "usage: selfsense " + cmd in capsys.readouterr().out


def test_installed_entry_point_runs():
    r = subprocess.run(
        [sys.executable, "-m", "selfsense.cli", "--help"], capture_output=True, text=True
    )
    assert r.returncode == 0 and "estimate" in r.stdout


@pytest.mark.slow
def test_demo_prints_the_table_and_writes_the_figure(tmp_path, capsys):
    fig = tmp_path / "demo.png"
    assert main(["demo", "--figure", str(fig), "--board", "seed", "--json", "-"]) == 0
    cap = capsys.readouterr()
    # with --json - the table goes to stderr and stdout holds the JSON alone
    assert "rise 4→16 mm (ms)" in cap.err and "seed paper" in cap.err and "board seed" in cap.err
    assert fig.stat().st_size > 10_000
    import json

    res = json.loads(cap.out)
    assert res["board"]["preset"] == "seed" and res["board"]["fs"] == 40e3


def test_estimate_a_recording(tmp_path, capsys):
    ca = 150e-12 + 100e-12 * np.linspace(0, 1, 30)
    rec = Recording({"codes": _codes(ca)}, {"codes": "code"}, {"board": as_json(MV_BOARD)})
    src = rec.save(tmp_path / "in.npz", chunk_rows=3000)
    out = tmp_path / "ca.csv"
    assert (
        main(
            [
                "estimate",
                str(src),
                "-o",
                str(out),
                "--window-length",
                "400",
                "--window",
                "rect",
                "--json",
                "-",
            ]
        )
        == 0
    )
    got = load(out)
    assert got.units["ca"] == "F" and len(got) == 30
    np.testing.assert_allclose(got["ca"], ca, rtol=2e-3)
    np.testing.assert_allclose(np.diff(got["t"]), 0.01)
    out = capsys.readouterr().out
    assert '"solved": 30' in out
    import json

    assert json.loads(out)["board"] == {"preset": None, **as_json(MV_BOARD)}  # the stored one
    assert load(tmp_path / "ca.csv").meta["board"] == as_json(MV_BOARD)


def test_estimate_errors_are_one_line_with_exit_code_2(tmp_path, capsys):
    assert main(["estimate", str(tmp_path / "missing.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("selfsense estimate: error:")
    bad = Recording({"x": np.zeros(10)}, {}, {"fs": 40e3, "f": 1e3}).save(tmp_path / "bad.npz")
    assert main(["estimate", str(bad)]) == 2
    assert "'codes' column" in capsys.readouterr().err
    assert main(["estimate"]) == 2


def _live(stream: bytes, argv: list[str]) -> int:
    """Run ``selfsense estimate --serial`` on a pseudo-terminal fed with ``stream``."""
    return run_serial(stream, argv)


@pytest.mark.parametrize("order", ["vnet,vm", "vm,vnet"])
def test_live_and_file_estimates_of_the_same_frames_agree(tmp_path, capsys, order):
    # One board file for both runs; a board whose stream is (Vm, Vnet) is put into the
    # library's (Vnet, Vm) by the readers. Live and file must give the same numbers.
    pytest.importorskip("serial")
    from selfsense.board import save
    from selfsense.io.board import encode_frame

    board = MV_BOARD.replace(order=order)
    save(board, tmp_path / "board.toml")
    ca = 300e-12 + 50e-12 * np.sin(np.linspace(0, 3, 20))
    codes = _codes(ca)
    raw = codes if order == "vnet,vm" else np.ascontiguousarray(codes[:, ::-1])
    stream = b"".join(encode_frame(i, raw[i * 400 : (i + 1) * 400]) for i in range(20))
    common = ["--board", str(tmp_path / "board.toml"), "--window-length", "400"]
    common += ["--window", "rect"]
    assert _live(stream, [*common, "--json", "-"]) == 0
    cap = capsys.readouterr()
    summary = json.loads(cap.out)  # with --json - stdout is the JSON alone
    assert summary["crc_errors"] == 0 and summary["format"] == "frames"
    lines = [ln.split("\t") for ln in cap.err.splitlines() if ln[:1].isdigit() and "\t" in ln]
    live = np.array([float(v[1]) for v in lines])
    assert len(live) == 20
    np.testing.assert_allclose(live, ca, rtol=2e-3)  # 1 mV codes: quantisation-limited

    rec = Recording({"codes": raw}, {"codes": "code"}, {})
    src = rec.save(tmp_path / "raw.npz")
    assert main(["estimate", str(src), "-o", str(tmp_path / "ca.npz"), *common, "--quiet"]) == 0
    capsys.readouterr()
    got = load(tmp_path / "ca.npz")
    np.testing.assert_allclose(live, got["ca"], rtol=1e-12, atol=0)


def test_live_mode_uses_the_board_chains(capsys):
    # Live frames of the seed board's real ADC codes: without its chains (the 20:1 Vnet
    # and 10:1 Vm attenuations, the low-pass) Ca would be read several times too high.
    pytest.importorskip("serial")
    from selfsense import sim
    from selfsense.io.board import encode_frame

    cfg = sim.seed_board()
    run = sim.simulate(cfg, 0.1, ca=470e-12)
    codes = np.ascontiguousarray(run.codes).astype(np.int16)
    stream = b"".join(encode_frame(i, codes[i * 400 : (i + 1) * 400]) for i in range(10))
    argv = ["--board", "seed", "--window-length", "400", "--window", "rect", "--json", "-"]
    assert _live(stream, argv) == 0
    err = capsys.readouterr().err  # the estimates, with --json - on stdout
    live = [float(ln.split("\t")[1]) for ln in err.splitlines() if ln[:1].isdigit()]
    np.testing.assert_allclose(live[1:], 470e-12, rtol=1e-3)


def test_bench_reports_numbers_with_units_in_the_keys(capsys):
    assert main(["bench", "--seconds", "0.01", "--json", "-"]) == 0
    cap = capsys.readouterr()
    res = json.loads(cap.out)
    assert "PhaseDetector" in cap.err  # the table goes to stderr with --json -
    assert res["pipeline_pairs_per_s"] > 1e6 and res["phase_detector_pairs_per_s"] > 1e6
    assert 0 < res["pid_run_s_per_step"] < 1e-5 and 0 < res["pipeline_chunk_s_per_call"] < 1e-2
    assert all(isinstance(v, float) for v in res.values())


@pytest.mark.slow
def test_every_commands_json_on_stdout_parses_alone(tmp_path, capsys):
    """With --json - the standard output is the JSON alone, for every command (the
    human text goes to standard error)."""
    rec = tmp_path / "sim.npz"
    runs = {
        "simulate": ["simulate", "--duration", "0.02", "-o", str(rec)],
        "estimate": ["estimate", str(rec)],
        "design": ["design"],
        "bench": ["bench", "--seconds", "0.005"],
        "control": ["control", "--upgrade", "--calibration-duration", "4", "--duration", "1"],
    }
    for name, argv in runs.items():
        assert main([*argv, "--json", "-"]) == 0, name
        cap = capsys.readouterr()
        res = json.loads(cap.out)  # nothing else on stdout
        assert isinstance(res, dict) and res, name
        assert cap.err.strip(), name  # the human text is still shown, on stderr


def test_calibrate_aligns_fits_and_writes_json_and_plot(tmp_path, capsys):
    from selfsense.calibration import Calibration

    rng = np.random.default_rng(3)
    t_las = np.arange(0, 120, 0.01)

    def drive(t):  # starts at rest
        return np.where(t > 10, 0.5 - 0.5 * np.cos(2 * np.pi * 0.1 * (t - 10)), 0.0)

    x_mm = 3.0 * drive(t_las)
    t_cap = np.sort(rng.uniform(5.0, 115.0, 6000))  # irregular board clock, 4 s ahead of the laser
    cap = 200.0 + 80.0 * drive(t_cap - 4.0) ** 0.8 + rng.normal(0, 0.2, t_cap.size)
    np.savetxt(tmp_path / "cap.csv", np.c_[cap, t_cap], delimiter=",")
    np.savetxt(tmp_path / "las.csv", np.c_[x_mm, t_las], delimiter=",")
    out = tmp_path / "cal.json"
    rc = main(
        [
            "calibrate",
            str(tmp_path / "cap.csv"),
            str(tmp_path / "las.csv"),
            "-o",
            str(out),
            "--plot",
            str(tmp_path / "cal.png"),
            "--max-lag",
            "10",
            "--json",
            "-",
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert '"lag"' in text
    import json

    res = json.loads(text)  # with --json - stdout is the JSON alone
    assert abs(abs(res["lag"]) - 4.0) < 0.05 and res["r2"] > 0.99
    cal = Calibration.from_json(out.read_text())
    assert abs(float(cal(280.0)) - 0.003) < 2e-4  # full stroke: 3 mm in metres
    assert (tmp_path / "cal.png").stat().st_size > 10_000


@pytest.mark.slow
def test_control_runs_a_reference_from_csv(tmp_path, capsys):
    ref = tmp_path / "ref.csv"
    t = np.linspace(0, 6, 61)
    np.savetxt(ref, np.c_[t, np.where(t < 3, 0.006, 0.012)], delimiter=",")
    assert (
        main(["control", "--reference", str(ref), "--plot", str(tmp_path / "c.png"), "--json", "-"])
        == 0
    )
    out = capsys.readouterr().out
    import json

    res = json.loads(out)  # with --json - stdout is the JSON alone
    assert res["rms_error_m"] < 0.0015  # includes the step transient
    assert res["board"]["preset"] == "seed" and res["plant"] == "circuit"


def test_design_recommends_rm(capsys):
    assert main(["design", "--json", "-", "--quiet"]) == 0
    import json

    res = json.loads(capsys.readouterr().out)
    assert 1e3 <= res["rm"] <= 10e6
    assert all(0 < s < 0.01 for s in res["relative_std"])
    assert res["board"]["preset"] == "seed" and res["update_rate_hz"] == 100.0


def test_design_takes_a_board_and_flags_override_it(tmp_path, capsys):
    import json

    from selfsense.board import Board, save

    def run(*args):
        assert main(["design", "--json", "-", "--quiet", *args]) == 0
        return json.loads(capsys.readouterr().out)

    up = run("--board", "upgrade")
    assert up["board"]["preset"] == "upgrade" and up["update_rate_hz"] == 1000.0
    assert up["board"]["vm"]["adc"]["bits"] == 16
    over = run("--board", "upgrade", "--f", "20000", "--supply", "trek_50_12")
    assert over["board"]["preset"] is None and over["board"]["f"] == 20000.0
    assert over["board"]["supply"]["rps"] == 1000.0
    path = tmp_path / "b.toml"
    save(Board.preset("firmware_v5"), path)
    from_file = run("--board", str(path))
    assert from_file["board"]["preset"] == "firmware_v5" and from_file == run(
        "--board", "firmware_v5"
    )
    assert main(["design", "--board", "nope", "--quiet"]) == 2


def test_simulate_then_estimate_recovers_the_capacitance(tmp_path, capsys):
    sim = tmp_path / "sim.npz"
    scen = tmp_path / "s.toml"
    scen.write_text(
        'transducer = "capacitor"\ncapacitance = 330e-12\nhv = "sine"\nhv_offset = 3000.0\n'
        'hv_amplitude = 1000.0\nhv_frequency = 2.0\nduration = 0.5\nsupply = "trek"\n'
    )
    assert main(["simulate", "--scenario", str(scen), "-o", str(sim), "--quiet"]) == 0
    rec = load(sim)
    assert rec["codes"].shape == (20000, 2) and rec.meta["fs"] == 40e3
    out = tmp_path / "ca.npz"
    assert (
        main(["estimate", str(sim), "-o", str(out), "--plot", str(tmp_path / "ca.png"), "--quiet"])
        == 0
    )
    ca = load(out)["ca"]
    # kV drive at 2 Hz under a Hann window, Trek noise on: within 0.5 % of the truth
    np.testing.assert_allclose(np.median(ca), 330e-12, rtol=5e-3)
    assert (tmp_path / "ca.png").stat().st_size > 5_000
    bad = tmp_path / "bad.toml"
    bad.write_text('colour = "red"\n')
    assert main(["simulate", "--scenario", str(bad), "-o", str(sim)]) == 2
    assert "unknown keys ['colour']" in capsys.readouterr().err


def test_simulate_a_hasel_under_a_sine(tmp_path):
    sim = tmp_path / "h.npz"
    assert (
        main(
            [
                "simulate",
                "--transducer",
                "peano",
                "--duration",
                "1",
                "-o",
                str(sim),
                "--quiet",
                "--plot",
                str(tmp_path / "s.png"),
            ]
        )
        == 0
    )
    assert (tmp_path / "s.png").stat().st_size > 10_000
    assert main(["estimate", str(sim), "-o", str(tmp_path / "c.npz"), "--quiet"]) == 0
    rec, est = load(sim), load(tmp_path / "c.npz")
    truth = np.interp(est["t"], np.arange(len(rec["ca_true"])) / rec.meta["fs"], rec["ca_true"])
    assert np.median(np.abs(est["ca"] / truth - 1)) < 0.01


def test_every_npz_the_cli_writes_is_flat_for_numpy(tmp_path, capsys):
    """np.load(path)[name] works on the recordings of simulate and estimate."""
    sim_out, est_out = tmp_path / "sim.npz", tmp_path / "ca.npz"
    assert main(["simulate", "--duration", "0.02", "-o", str(sim_out), "--quiet"]) == 0
    assert main(["estimate", str(sim_out), "-o", str(est_out), "--quiet"]) == 0
    capsys.readouterr()
    with np.load(sim_out) as z:
        assert z["codes"].shape == (len(load(sim_out)), 2)
    with np.load(est_out) as z:
        ca = z["ca"]
    np.testing.assert_array_equal(ca, load(est_out)["ca"])
    assert ca.ndim == 1 and len(ca) == 2  # 20 ms in ten-cycle windows of 1 kHz
