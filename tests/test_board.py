"""The one description of a set-up: presets against their sources, files, errors naming
the key, and one board travelling the whole path."""

from __future__ import annotations

import json
import math
import pickle

import numpy as np
import pytest
from selfsense import Adc, Board, Chain, Circuit, Clamp, Supply
from selfsense.board import as_json, dumps, load, resolve, save
from selfsense.errors import ParameterError, ParameterTypeError, UnknownNameError

#: The constants each preset must carry, as their sources give them (the authors' MATLAB
#: HV script and firmware versions; the seed paper for the board). One table: the core's
#: presets are checked against it, nothing else restates them.
SOURCES = {
    "seed": dict(rm=31.1e3, ct=220e-12, rs=1.0, rps=70.742, rpp=6.435e9, cf=3000e-12),
    "upgrade": dict(rm=31.1e3, ct=220e-12, rs=1.0, rps=70.742, rpp=6.435e9, cf=3000e-12),
    "firmware_v4_collect": dict(
        rm=31.1e3, ct=220e-12, rs=1.0, rps=70_000.742, rpp=6.435e9, cf=4022e-12
    ),
    "firmware_v4": dict(rm=31.1e3, ct=220e-12, rs=1.0, rps=2680.0, rpp=956.6e3, cf=3135e-12),
    "firmware_v5": dict(rm=31.11e3, ct=220e-12, rs=3710.0, rps=2650.0, rpp=987.6e3, cf=3113e-12),
}
RATES = {"seed": (1e3, 40e3, 12), "upgrade": (10e3, 1e6, 16)}


@pytest.mark.parametrize("name", Board.presets())
def test_presets_hold_their_sources_constants(name):
    b = Board.preset(name)
    want = SOURCES[name]
    got = dict(
        rm=b.circuit.rm,
        ct=b.circuit.ct,
        rs=b.circuit.rs,
        rps=b.supply.rps,
        rpp=b.supply.rpp,
        cf=b.supply.cf,
    )
    assert got == want
    assert b.circuit.rp is None and b.supply.r_source == math.inf
    f, fs, bits = RATES.get(name, RATES["seed"])
    assert (b.f, b.fs, b.vm.adc.bits, b.vnet.adc.bits) == (f, fs, bits, bits)
    assert b.order == "vnet,vm" and b.columns == (0, 1)


def test_firmware_channel_gains_are_volts_per_code():
    # Gain_T (Vnet) and Gain_R (Vm) of the V4-collect firmware: network volts per code
    b = Board.preset("firmware_v4_collect")
    per_code = {k: c.adc.lsb / (c.gain * c.attenuation) for k, c in (("T", b.vnet), ("R", b.vm))}
    assert per_code["T"] == pytest.approx(0.02996, rel=1e-14)
    assert per_code["R"] == pytest.approx(0.00717, rel=1e-14)


def test_seed_chains_are_the_simulators_and_the_pipelines():
    # the single truth behind the 3.7x live-mode error: the Vnet channel is 20:1, Vm 10:1
    b = Board.seed()
    assert (b.vnet.attenuation, b.vm.attenuation) == (0.05, 0.1)
    assert Chain.seed_board() == b.vm and Chain.upgrade_1mhz() == Board.upgrade().vm
    assert Circuit.authors_board() == b.circuit and Supply.authors_matlab() == b.supply


@pytest.mark.parametrize("fmt", ["toml", "json"])
@pytest.mark.parametrize("name", Board.presets())
def test_files_round_trip_exactly(tmp_path, name, fmt):
    b = Board.preset(name).replace(
        circuit={"rp": 2e9}, supply={"r_source": 5e6}, clamp={"v": math.inf}, order="vm,vnet"
    )
    p = tmp_path / f"b.{fmt}"
    save(b, p)
    assert load(p) == b
    assert Board.from_dict(b.to_dict()) == b
    assert pickle.loads(pickle.dumps(b)) == b
    if fmt == "json":
        json.loads(p.read_text())  # strict JSON: infinities are written as "inf"
        assert '"inf"' in p.read_text()


def test_a_file_may_hold_only_what_differs_from_a_preset(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text('preset = "upgrade"\nf = 12000.0\n[circuit]\nrs = 3710.0\n[vm.adc]\nbits = 14\n')
    b = load(p)
    assert b == Board.upgrade().replace(f=12e3, circuit={"rs": 3710.0}, vm={"adc": {"bits": 14}})
    assert resolve(p) == b and resolve(str(p)) == b and resolve("upgrade") == Board.upgrade()
    assert resolve(None) == Board.seed() and resolve(b.to_dict()) == b


def test_save_is_atomic_and_refuses_what_it_cannot_write(tmp_path):
    p = tmp_path / "b.toml"
    save(Board.seed(), p)
    before = p.read_bytes()
    with pytest.raises(ParameterTypeError, match="^board: expected a Board, got dict$"):
        save({"f": 1.0}, p)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"a board file is \.toml or \.json"):
        save(Board.seed(), tmp_path / "b.yaml")
    assert p.read_bytes() == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["b.toml"]  # no temporary left


@pytest.mark.parametrize(
    "d, cls, message, parameter",
    [
        (
            {"vm": {"gian": 1.0}},
            UnknownNameError,
            "board.vm.gian: unknown key (known: gain, attenuation, cutoff, q, offset, adc)",
            "board.vm.gian",
        ),
        (
            {"board": 1},
            UnknownNameError,
            "board.board: unknown key (known: preset, circuit, supply, clamp, vnet, vm, f, "
            "amplitude, fs, order)",
            "board.board",
        ),
        (
            {"preset": "seeed"},
            UnknownNameError,
            'preset "seeed" is not a board preset (known: seed, upgrade, firmware_v4_collect, '
            "firmware_v4, firmware_v5)",
            "preset",
        ),
        (
            {"circuit": {"rm": "31k"}},
            ParameterTypeError,
            'board.circuit.rm: expected a number, got the string "31k"',
            "board.circuit.rm",
        ),
        (
            {"fs": True},
            ParameterTypeError,
            "board.fs: expected a number, got a bool",
            "board.fs",
        ),
        (
            {"vm": {"adc": {"bits": 12.5}}},
            ParameterTypeError,
            "board.vm.adc.bits: expected an integer",
            "board.vm.adc.bits",
        ),
        (
            {"order": "vm"},
            ParameterError,
            'board.order = "vm" is not a channel order: expected "vnet,vm" or "vm,vnet"',
            "board.order",
        ),
        (
            {"f": 30e3},
            ParameterError,
            "f = 30000 is out of range: requires 0 < f < fs/2 (lower bound 0, upper bound 20000)",
            "f",
        ),
        (
            {"supply": {"r_source": 0.0}},
            ParameterError,
            "r_source = 0 is out of range: requires 0 < r_source <= inf (lower bound 0, upper "
            "bound inf)",
            "r_source",
        ),
    ],
)
def test_bad_fields_are_named(d, cls, message, parameter):
    with pytest.raises(cls) as e:
        Board.from_dict(d)
    assert str(e.value) == message
    assert e.value.parameter == parameter


def test_unparsable_files_name_the_file(tmp_path):
    p = tmp_path / "b.toml"
    p.write_text("f = = 1\n")
    with pytest.raises(ParameterError, match=r"b\.toml' is not valid TOML"):
        load(p)
    with pytest.raises(ParameterError, match="cannot read"):
        load(tmp_path / "missing.json")


def test_parts_are_frozen_and_replace_validates():
    b = Board.seed()
    with pytest.raises(AttributeError):
        b.fs = 1.0  # type: ignore[misc]
    with pytest.raises(ParameterError, match="^gain = -1 is out of range"):
        b.vm.replace(gain=-1.0)
    assert b.replace(vm=b.vm.with_gain(2.0)).vm.gain == 2.0
    assert b.vm.replace(adc=Adc(14, 0.0, 3.3)).adc == Adc(14, 0.0, 3.3)
    assert Clamp() == b.clamp and repr(b) == 'Board.preset("seed")'
    assert as_json(Board.seed())["circuit"]["rp"] == "inf"
    assert dumps(b, "json") != dumps(b, "toml")


@pytest.mark.parametrize("order", ["vnet,vm", "vm,vnet"])
def test_detector_and_solve_take_the_board(order):
    from selfsense import sim, solve_capacitance
    from selfsense.demod import board_phasors

    b = Board.upgrade().replace(order=order)
    codes = sim.simulate(sim.SimulationConfig(board=b), 0.01, ca=470e-12).codes  # (Vnet, Vm)
    raw = codes if order == "vnet,vm" else codes[:, ::-1]  # what this board streams
    vnet, vm = board_phasors(raw, b, window="rect")
    assert len(vnet) == 10  # ten tone cycles per window: 1 kHz updates at 1 MHz / 10 kHz
    assert abs(vnet[1:] / 12.0 - 1).max() < 1e-4  # the chain is de-embedded
    ca = solve_capacitance(vnet, vm, board=b)
    assert abs(ca[1:] / 470e-12 - 1).max() < 1e-4  # 16-bit codes: quantisation-limited
    same = solve_capacitance(vnet, vm, b.circuit, b.supply, b.f)
    assert np.array_equal(ca, same)
    with pytest.raises(ParameterError, match="^solve_capacitance: circuit is needed"):
        solve_capacitance(vnet, vm)


def test_the_hv_side_transfer_is_the_simulators():
    # the core's forward model carries the HV side's transfer into the network (vm_hv);
    # checked against the time-domain simulator on a supply whose Rpp and source
    # resistance are comparable to its Rps + 1/(jωCf), where where they hang matters
    from selfsense import Supply, forward, sim

    b = Board.upgrade().replace(supply=Supply.firmware_v5().replace(r_source=2e6))
    f_hv, ca = 7e3, 470e-12
    cfg = sim.SimulationConfig(board=b, tones=[], substeps=4)
    n = 20_000  # 20 ms at 1 MHz: 140 cycles
    t = np.arange(n) / b.fs
    run = sim.simulate(
        cfg, n / b.fs, ca=ca, command=lambda tt: 1.0 * np.cos(2 * np.pi * f_hv * tt), record=True
    )
    vm = run.internals["vm"][n // 2 :]  # after the start transient (τ well below 10 ms)
    z = 2 * np.mean(vm * np.exp(-2j * np.pi * f_hv * t[n // 2 :]))
    want = complex(forward(ca, b.circuit, b.supply, f_hv, 12.0).vm_hv)
    # measured 1.4e-4 (the integrated HV path at 4 substeps and the mean over 70 cycles);
    # the HV source behind Zs = Rps + 1/(jωCf) alone would be 1.2e-2 off on this board
    assert z == pytest.approx(want, rel=5e-4)
    assert abs(want) > 1e-3  # a transfer that matters here


def test_a_twos_complement_adc_reads_as_its_straight_binary_twin():
    # the same converter reporting codes from -2^(bits-1) (an int16 stream of a bipolar
    # ADC): the board says so with offset_code, and every reader gives the same numbers
    from selfsense import sim
    from selfsense.errors import ParameterError
    from selfsense.health import Fault, HealthConfig
    from selfsense.pipeline import build_pipeline

    straight = Board.seed()
    twos = straight.replace(
        vnet={"adc": {"offset_code": -2048}}, vm={"adc": {"offset_code": -2048}}
    )
    assert twos.vm.adc.code_range == (-2048.0, 2047.0)
    assert load_roundtrip(twos) == twos
    codes = sim.simulate(sim.SimulationConfig(board=straight), 0.05, ca=470e-12).codes
    shifted = (codes.astype(np.int32) - 2048).astype(np.int16)
    a = build_pipeline(board=straight, window_length=400, health=HealthConfig()).process(codes)
    b = build_pipeline(board=twos, window_length=400, health=HealthConfig()).process(shifted)
    # equal to rounding: the shift is a DC step that the window's sum cancels only to an ulp
    np.testing.assert_allclose(b["ca"], a["ca"], rtol=1e-12, atol=0)
    np.testing.assert_array_equal(a["faults"], b["faults"])
    assert not (a["faults"] & Fault.CLIPPED).any()
    # the rails are the offset code's: a stream pinned at -2048 is clipped, one at 0 is not
    rail = np.full((400, 2), -2048, np.int16)
    rail[:, 0] = shifted[:400, 0]
    r = build_pipeline(board=twos, window_length=400, health=HealthConfig()).process(rail)
    assert r["faults"][0] & Fault.CLIPPED
    # the simulator writes unsigned codes: a negative offset is refused by name, a positive
    # one shifts every code
    with pytest.raises(ParameterError, match="^offset_code = -2048 is out of range"):
        sim.simulate(sim.SimulationConfig(board=twos), 0.001, ca=470e-12)
    up = straight.replace(vm={"adc": {"offset_code": 100}})
    c2 = sim.simulate(sim.SimulationConfig(board=up), 0.05, ca=470e-12).codes
    np.testing.assert_array_equal(c2[:, 1], codes[:, 1] + 100)
    np.testing.assert_array_equal(c2[:, 0], codes[:, 0])


def load_roundtrip(board: Board) -> Board:
    return Board.from_dict(json.loads(dumps(board, "json")))
