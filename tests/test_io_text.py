"""The authors' firmware line-text streams: every split, CRLF/LF/CR mixes, garbage and
partial lines counted never fatal, the three layouts to SI, sniffing text from frames, and
the stream through a pseudo-terminal at the firmware's 115200 baud."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _pty import fed_port
from hypothesis import given
from hypothesis import strategies as st
from selfsense.errors import ParameterError, UnknownNameError
from selfsense.io.board import encode_frame
from selfsense.io.text import LineReader, sniff, to_si
from selfsense.solve import forward


def stream_of(lines, ends):
    return b"".join(line.encode() + ends[i % len(ends)] for i, line in enumerate(lines))


CA_PF = [f"{v:.2f}" for v in np.linspace(180.0, 260.0, 40)]


@given(cuts=st.lists(st.integers(0, 2000), max_size=30))
def test_any_split_and_any_line_end_give_the_same_readings(cuts):
    data = stream_of(CA_PF, [b"\r\n", b"\n", b"\r"])
    cuts = sorted({c for c in cuts if c < len(data)})
    r = LineReader("capacitance")
    got = []
    for a, b in zip([0, *cuts], [*cuts, len(data)], strict=True):
        got += r.feed(data[a:b], t=0.0)
    assert [s.values[0] for s in got] == [float(v) for v in CA_PF]
    assert r.stats.malformed == 0 and r.stats.readings == len(CA_PF)


def test_garbage_banners_and_broken_lines_are_counted_not_fatal():
    data = (
        b"Teensy ready\r\n"  # a banner
        + b"201.5\r\n"
        + b"\x00\xff\xfe binary\n"  # noise on the line
        + b"202.5\n"
        + b"20x.1\n"  # a garbled reading
        + b"1 2\n"  # wrong column count for the layout
        + b"nan\n"  # the board's own failed solve: passed on, counted
        + b"203.5\r"
        + b"7" * 1000  # a run without line end (binary stream, stuck board)
        + b"\n204.5\n"
        + b"205"  # the last line, unterminated
    )
    r = LineReader("capacitance", max_line=64)
    got = r.feed(data, t=1.0)
    vals = [s.values[0] for s in got]
    assert len(vals) == 5
    finite = [v for v in vals if not math.isnan(v)]
    assert finite == [201.5, 202.5, 203.5, 204.5]
    assert r.stats.non_finite == 1
    assert r.stats.malformed == 5  # banner, noise, garbled, two columns, over-long
    assert "Teensy ready" in r.stats.examples[0]
    assert any("longer than 64" in e for e in r.stats.examples)
    assert [s.values for s in r.finish(t=2.0)] == [(205.0,)]  # the partial last line
    assert r.finish() == []


def test_auto_layout_decides_on_the_first_line_of_numbers_and_says_why():
    r = LineReader()
    r.feed(b"hello\n12.5 0.41 3.98\n13.0 0.40 3.98\n250.0\n")
    assert r.layout == "phasor" and r.decided_by == "three numbers per line"
    assert r.stats.readings == 2 and r.stats.malformed == 2  # the banner, the 1-column line
    r = LineReader()
    r.feed(b"250.0\n251.0\n")
    assert r.layout == "capacitance" and r.decided_by == "one number per line"
    with pytest.raises(UnknownNameError, match="layout"):
        LineReader("cap")
    with pytest.raises(ParameterError, match="max_line"):
        LineReader(max_line=2)


def test_time_stamps_come_from_the_clock_on_receipt():
    ticks = iter([10.0, 11.0, 12.0])
    r = LineReader("displacement", clock=lambda: next(ticks))
    a = r.feed(b"4.0\n4.1")
    b = r.feed(b"\n4.2\n")
    assert [(s.t, s.values[0]) for s in a + b] == [(10.0, 4.0), (11.0, 4.1), (11.0, 4.2)]


def test_one_value_layouts_to_si_with_units():
    v = np.array([[250.0], [260.0]])
    np.testing.assert_allclose(to_si("capacitance", v)["ca"], [250e-12, 260e-12])
    np.testing.assert_allclose(to_si("capacitance", v, unit="nF")["ca"], [250e-9, 260e-9])
    assert list(to_si("capacitance", v, unit="arbitrary")) == ["ca_arbitrary"]
    np.testing.assert_allclose(to_si("displacement", v / 10)["x"], [0.025, 0.026])
    with pytest.raises(UnknownNameError, match="unit for the capacitance layout"):
        to_si("capacitance", v, unit="furlong")
    with pytest.raises(UnknownNameError, match="layout"):
        to_si("cap", v)


@pytest.mark.parametrize("sign", [1, -1])
def test_phasor_columns_solve_to_the_forward_models_capacitance(sign):
    """theta |V_Rm| |V_Tot| printed by the firmware (degrees, volts), built from our
    forward model on the seed board, solve back to Ca (either sign convention of theta)."""
    from selfsense.board import resolve

    b = resolve("seed")
    cas = np.array([150e-12, 220e-12, 400e-12])
    rows = []
    for ca in cas:
        p = forward(ca, b.circuit, b.supply, b.f, 12.0)
        vm = complex(p.vm)
        rows.append((sign * math.degrees(np.angle(vm)), abs(vm), 12.0))
    text = "".join(f"{t:.6f} {m:.9f} {n:.3f}\r\n" for t, m, n in rows).encode()
    r = LineReader()
    got = r.feed(text)
    assert r.layout == "phasor"
    out = to_si("phasor", np.array([s.values for s in got]), board=b)
    assert np.all(out["status"] == 0)
    np.testing.assert_allclose(out["ca"], cas, rtol=1e-5)  # printed to 6-9 digits


def test_sniff_tells_frames_from_text():
    frame = encode_frame(0, np.zeros((10, 2), np.int16))
    assert sniff(frame) == "frames"
    assert sniff(b"\x13\x00" + frame) == "frames"  # mid-stream start
    assert sniff(b"201.5\r\n202.5\r\n") == "text"
    assert sniff(b"") == "unknown"
    assert sniff(bytes(range(256))) == "unknown"


def test_over_a_pseudo_terminal_at_115200_baud():
    pytest.importorskip("serial")
    lines = [*CA_PF, "garbage line", *CA_PF]
    data = stream_of(lines, [b"\r\n", b"\n"]) + b"999"  # partial last line
    with fed_port(data, 37, baudrate=115200) as port:
        r = LineReader()
        got = list(r.read(port, 256))
    got += r.finish()
    assert r.layout == "capacitance"
    assert [s.values[0] for s in got] == [float(v) for v in [*CA_PF, *CA_PF]] + [999.0]
    assert r.stats.malformed == 1
    ts = np.array([s.t for s in got])
    assert np.all(np.diff(ts) >= 0)
