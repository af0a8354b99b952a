"""The board's serial frames: encoding, a resynchronising reader, gaps, a real pty link."""

from __future__ import annotations

import numpy as np
import pytest
from _pty import fed_port
from selfsense.io.board import FrameReader, crc16, encode_frame


def _frames(n=10, count=100, ch=2, start=0):
    rng = np.random.default_rng(1)
    blocks = [rng.integers(0, 4096, size=(count, ch)).astype(np.uint16) for _ in range(n)]
    return blocks, b"".join(encode_frame(start + i, b) for i, b in enumerate(blocks))


def test_crc_check_value():
    assert crc16(b"123456789") == 0x29B1


@pytest.mark.parametrize("split", [1, 7, 64, 10_000])
def test_any_byte_split_decodes_every_frame(split):
    blocks, stream = _frames()
    r = FrameReader()
    got = []
    for i in range(0, len(stream), split):
        got += r.feed(stream[i : i + split])
    assert [f.seq for f in got] == list(range(10))
    for f, b in zip(got, blocks, strict=True):
        np.testing.assert_array_equal(f.data, b)
    assert r.stats.crc_errors == 0 and r.stats.bytes_skipped == 0


def test_garbage_corruption_and_dropped_bytes_resynchronise_and_report_gaps():
    blocks, stream = _frames(n=12)
    size = len(stream) // 12
    s = bytearray(b"\x00\xa5\x13garbage" + stream)
    off = 11
    s[off + 3 * size + 40] ^= 0xFF  # corrupt frame 3's payload: CRC error
    del s[off + 6 * size + 20 : off + 6 * size + 30]  # drop bytes inside frame 6
    r = FrameReader()
    got = r.feed(bytes(s))
    seqs = [f.seq for f in got]
    assert seqs == [0, 1, 2, 4, 5, 7, 8, 9, 10, 11]
    assert r.stats.crc_errors >= 1
    assert [(g.after_seq, g.frames, g.samples) for g in r.stats.gaps] == [(2, 1, 100), (5, 1, 100)]
    assert r.stats.frames_lost == 2
    for f in got:
        np.testing.assert_array_equal(f.data, blocks[f.seq])


def test_sequence_wraps_without_a_false_gap():
    _, stream = _frames(n=3, start=2**32 - 2)
    r = FrameReader()
    got = r.feed(stream)
    assert [f.seq for f in got] == [2**32 - 2, 2**32 - 1, 0]
    assert r.stats.gaps == []


def test_float_frames_and_encode_errors():
    cap = np.linspace(100e-12, 300e-12, 50, dtype=np.float32)
    (f,) = FrameReader().feed(encode_frame(7, cap))
    assert f.kind == 3 and f.data.shape == (50, 1)
    np.testing.assert_array_equal(f.data[:, 0], cap)
    with pytest.raises(TypeError, match="dtype float64 cannot be framed"):
        encode_frame(0, np.zeros(4))
    with pytest.raises(ValueError, match="count = 5000"):
        encode_frame(0, np.zeros((5000, 1), np.int16))
    with pytest.raises(ValueError, match="channels = 9"):
        encode_frame(0, np.zeros((5, 9), np.int16))


def test_over_a_pseudo_terminal_with_pyserial():
    pytest.importorskip("serial")
    blocks, stream = _frames(n=50, count=200)
    with fed_port(stream, 997, baudrate=9600) as port:
        got = list(FrameReader().read(port, 4096))
    assert [f.seq for f in got] == list(range(50))
    np.testing.assert_array_equal(np.concatenate([f.data for f in got]), np.concatenate(blocks))


def test_duplicated_rewound_and_reset_sequences_are_not_gaps():
    blocks, _ = _frames(n=1, count=10)
    f = lambda seq: encode_frame(seq, blocks[0])  # noqa: E731
    r = FrameReader()
    got = r.feed(f(5) + f(6) + f(6) + f(7) + f(9) + f(0) + f(1) + f(3) + f(2))
    assert [g.seq for g in got] == [5, 6, 7, 9, 0, 1, 3, 2]  # the duplicate dropped
    s = r.stats
    assert s.duplicates == 1
    assert [(g.after_seq, g.frames, g.samples) for g in s.gaps] == [(7, 1, 10), (1, 1, 10)]
    # the reset to 0 and the step back from 3 to 2 are restarts, nothing lost
    assert [(x.after_seq, x.seq) for x in s.restarts] == [(9, 0), (3, 2)]
    assert s.frames_lost == 2
    # the wrap from 2**32 - 1 to 0 is the normal next frame
    r = FrameReader()
    r.feed(f(0xFFFFFFFE) + f(0xFFFFFFFF) + f(0) + f(1))
    assert r.stats.gaps == [] and r.stats.restarts == [] and r.stats.duplicates == 0
