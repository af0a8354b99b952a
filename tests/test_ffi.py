"""The C ABI (crates/selfsense-ffi): its C example, compiled with the system C compiler
against include/selfsense.h and linked with the host staticlib, gives the Python
pipeline's Ca and PID commands on the same ADC codes, and every bad call returns its
status with a message naming the parameter while the pipeline stays usable."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

# builds the staticlib with cargo (about 10 s with the workspace built)
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
CRATE = ROOT / "crates" / "selfsense-ffi"
FS, F, N, WINDOWS = 40e3, 1e3, 400, 20
# the controller of the comparison: gains in V/F (10 pF of error is 20 V proportional)
PID = dict(kp=2e12, ki=5e13, kd=1e9, out_min=0.0, out_max=6000.0)
FILTER, SETPOINT, CHUNK = 50.0, 230e-12, 777

# status codes of include/selfsense.h
SS_OK, SS_ERR_NULL, SS_ERR_CONFIG, SS_ERR_CAPACITY, SS_ERR_ALLOC = 0, -1, -2, -3, -5
SS_ERR_UNSUPPORTED = -6


def _cargo_target_dir() -> Path:
    """The workspace's target directory as cargo resolves it (``CARGO_TARGET_DIR`` too)."""
    out = subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return Path(json.loads(out)["target_directory"])


@pytest.fixture(scope="module")
def program(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The C example linked against the freshly built host staticlib.

    Returns
    -------
    pathlib.Path
        The executable.
    """
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler `cc` on PATH: the C ABI example cannot be compiled")
    # the crate declares only its rlib: the staticlib is asked for here
    subprocess.run(
        ["cargo", "rustc", "-p", "selfsense-ffi", "--release", "--lib", "--quiet"]
        + ["--crate-type", "staticlib"],
        cwd=ROOT,
        check=True,
        env={**os.environ, "CARGO_TERM_COLOR": "never"},
    )
    lib = _cargo_target_dir() / "release" / "libselfsense_ffi.a"
    assert lib.is_file(), lib
    exe = tmp_path_factory.mktemp("ffi") / "pipeline"
    # the system libraries rustc's --print native-static-libs names for a std staticlib
    system = ["-lm", "-lpthread"] + (["-ldl"] if sys.platform.startswith("linux") else [])
    subprocess.run(
        [cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O1"]
        + ["-I", str(CRATE / "include"), str(CRATE / "examples" / "pipeline.c"), str(lib)]
        + system
        + ["-o", str(exe)],
        check=True,
    )
    return exe


def _codes() -> np.ndarray:
    """The seed board's network from the forward model, Ca swept 200 +- 60 pF: int16
    (Vnet, Vm) pairs at 1000 codes per volt, a 12 V tone (as ``scripts/mcu.py`` makes its
    vector)."""
    from selfsense.board import resolve
    from selfsense.solve import forward_codes

    b = resolve("seed")
    cas = 200e-12 + 60e-12 * np.sin(np.linspace(0, 3, WINDOWS))
    return forward_codes(cas, b.circuit, b.supply, F, FS, N).astype("<i2")


def _python_records(codes: np.ndarray) -> np.ndarray:
    """The Python (core) pipeline of the C example's configuration on ``codes``."""
    from selfsense.board import resolve
    from selfsense.pipeline import build_pipeline

    b = resolve("seed")
    p = build_pipeline(
        F,
        FS,
        N,
        circuit=b.circuit,
        supply=b.supply,
        algorithm="iq",
        window="rect",
        method="phasor",
        filter_cutoff=FILTER,
        pid=PID,
    )
    p.setpoint = SETPOINT
    return p.process(np.ascontiguousarray(codes))


def _lines(out: str, key: str) -> list[list[str]]:
    return [line.split()[1:] for line in out.splitlines() if line.split()[:1] == [key]]


def test_the_c_pipeline_gives_the_python_pipelines_ca_and_commands(
    program: Path, tmp_path: Path
) -> None:
    codes = _codes()
    path = tmp_path / "codes.bin"
    path.write_bytes(codes.tobytes())
    args = [FS, F, N, CHUNK, FILTER, *PID.values(), SETPOINT]
    out = subprocess.run(
        [str(program), "run", str(path), *map(repr, args)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    # ss_config_default's circuit and supply are the seed board's
    from selfsense.board import resolve

    b = resolve("seed")
    rp = np.inf if b.circuit.rp is None else b.circuit.rp
    circuit = [b.circuit.rm, b.circuit.ct, b.circuit.rs, rp]
    supply = [b.supply.rps, b.supply.rpp, b.supply.cf, b.supply.r_source]
    assert [float(v) for v in _lines(out, "circuit")[0]] == circuit
    assert [float(v) for v in _lines(out, "supply")[0]] == supply
    assert _lines(out, "abi") == [["1", "1"]]
    ref = _python_records(codes)
    assert len(ref) == WINDOWS
    assert _lines(out, "windows") == [[str(WINDOWS)]]
    ca = np.array([float(v) for i, v in _lines(out, "ca")])
    cmd = np.array([float(v) for i, v in _lines(out, "command")])
    assert [int(i) for i, _ in _lines(out, "ca")] == list(range(WINDOWS))
    # the same core arithmetic (the blocks are cut elsewhere: the I/Q sums' last bits)
    np.testing.assert_allclose(ca, ref["ca"], rtol=1e-12, atol=0)
    scale = float(np.max(np.abs(ref["command"])))
    np.testing.assert_allclose(cmd, ref["command"], rtol=0, atol=1e-12 * scale)
    # real values: Ca near the sweep, commands that move inside the limits
    sweep = 200e-12 + 60e-12 * np.sin(np.linspace(0, 3, WINDOWS))
    np.testing.assert_allclose(ca, sweep, rtol=5e-3)
    assert np.all(ref["solve_status"] == 0)
    # the command falls while Ca is above the setpoint, is held at out_min = 0 V, and rises
    assert 50.0 < scale <= 6000.0 and np.all((cmd >= 0.0) & (cmd <= 6000.0))
    assert np.sum(cmd == 0.0) >= 5 and np.sum(cmd > 1.0) >= 8
    # every block that completed windows was first offered one record too few: refused,
    # nothing written, and (the records above equal Python's) the state unchanged
    refused = _lines(out, "capacity")
    assert len(refused) >= WINDOWS * N // CHUNK - 1
    assert refused == [[str(SS_ERR_CAPACITY), "0"]] * len(refused)


def _cases(out: str) -> dict[str, str]:
    """``case <name> <rest>`` lines of the C example's error run: name to rest."""
    cases = {}
    for line in out.splitlines():
        if line.startswith("case "):
            name, _, rest = line[5:].partition(" ")
            cases[name] = rest
    return cases


def _limit_memory() -> None:
    """Limit the child's address space to 256 MiB (where the limit is enforced)."""
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (256 << 20, 256 << 20))


def test_bad_calls_return_their_status_and_name_the_parameter(program: Path) -> None:
    # Linux enforces an address-space limit: there a pipeline too large for it is tried
    limited = sys.platform.startswith("linux")
    out = subprocess.run(
        [str(program), "errors", *(["huge"] if limited else [])],
        check=True,
        capture_output=True,
        text=True,
        preexec_fn=_limit_memory if limited else None,
    ).stdout
    c = _cases(out)
    if limited:
        # refused before the core allocates (which would abort the program)
        assert c["window_length_huge"] == (
            f"{SS_ERR_ALLOC} could not allocate 671088768 bytes for the pipeline "
            "(a smaller window_length or a larger hop needs less)"
        )
    assert c["new_null_cfg"] == str(SS_ERR_NULL)
    assert c["new_null_out"] == str(SS_ERR_NULL)

    def config(name: str, starts: str) -> None:
        status, msg = c[name].split(" ", 1)
        assert int(status) == SS_ERR_CONFIG, (name, msg)
        assert msg.startswith(starts), (name, msg)

    config("window_length_1", "window_length = 1 is out of range: requires 2 <= window_length")
    config("f_nyquist", "f = 20000 is out of range: requires 0 < f < fs/2")
    config("hop_0", "hop = 0 is out of range")
    config("algorithm_99", "algorithm = 99 is not one of SS_ALGORITHM_IQ (0)")
    config("method_99", "method = 99 is not one of SS_METHOD_PHASOR_RS (0)")
    config("rm_negative", "rm = -1 is out of range")
    config("filter_cutoff_inf", "filter_cutoff = inf is out of range")
    config("out_max_below_out_min", "out_max = 0 is out of range: requires out_min < out_max")
    # the demodulators made for microcontrollers build like the others
    for name in ("iq_f32", "iq_q15"):
        assert c[f"algorithm_{name}"] == f"{SS_OK} ", name
    # a small message buffer: cut to 7 bytes and the NUL
    assert c["truncated"] == f"{SS_ERR_CONFIG} 7 window_"
    # processing: NULL pointers and a too-small buffer, each named, nothing written
    assert c["process_null_p"] == str(SS_ERR_NULL)
    for name in ("codes", "out", "written"):
        assert c[f"process_null_{name}"] == f"{SS_ERR_NULL} 0 {name} is NULL"
    status, written, msg = c["process_capacity"].split(" ", 2)
    assert (int(status), int(written)) == (SS_ERR_CAPACITY, 0)
    assert msg.startswith("capacity = 1 records is too small: the block completes 2 windows")
    assert c["last_error_length"] == f"{len(msg)} {len(msg)}"
    assert c["outputs_for"] == "2 0"
    # ... and then the pipeline runs exactly as a fresh one
    assert c["usable"] == f"{SS_OK} 2 "
    status, written, same, ca = c["fresh"].split()
    assert (int(status), int(written), same) == (SS_OK, 2, "1")
    assert 1e-12 < float(ca) < 1e-9
    assert c["setpoint"] == f"{SS_OK} {SS_ERR_NULL}"
    assert c["last"] == f"{SS_OK} 1 {SS_ERR_NULL} {SS_ERR_NULL}"
    assert c["reset"] == f"{SS_OK} {SS_ERR_NULL} 0"
    # every status has its own static message; unknown codes say so
    statuses = dict(
        v[1:] for v in (line.split(" ", 2) for line in out.splitlines()) if v[0] == "status"
    )
    assert sorted(map(int, statuses)) == [-7, -6, -5, -4, -3, -2, -1, 0, 99]
    assert statuses["0"] == "ok" and statuses["99"] == "unknown status"
    assert len(set(statuses.values())) == len(statuses)
    assert "too small" in statuses[str(SS_ERR_CAPACITY)] and "NULL" in statuses[str(SS_ERR_NULL)]
    # the header's layout as the C compiler sees it: 13 doubles, a 168-byte config
    assert _lines(out, "abi") == [["1", "1", "104", "168"]]
