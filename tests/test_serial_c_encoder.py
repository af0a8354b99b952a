"""The C encoder in docs/serial-protocol.md, compiled as it stands there with the system C
compiler, writes frames that FrameReader decodes bit for bit (sequence wrap, a dropped
frame reported as one gap, out-of-format arguments refused)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from selfsense.io.board import FrameReader, crc16, encode_frame

DOC = Path(__file__).resolve().parents[1] / "docs" / "serial-protocol.md"

MAIN = r"""
#include <stdio.h>

int main(void) {
    static uint8_t frame[SS_HEADER + 4096 * 8 * 2 + 2];
    static int16_t buf[300 * 2];
    uint32_t seq = 0xFFFFFFFDu; /* wraps after three frames */
    for (int f = 0; f < 8; f++) {
        for (int i = 0; i < 300; i++) {
            buf[2 * i] = (int16_t)(2048 + 1000 * ((i + 37 * f) % 7) - 3000);
            buf[2 * i + 1] = (int16_t)(-32768 + 97 * i + f);
        }
        size_t len = ss_encode_int16(frame, seq++, buf, 300, 2);
        if (len != ss_frame_size(300, 2, 2)) return 3;
        if (f == 5) continue; /* dropped on the link: the host sees a gap */
        fwrite(frame, 1, len, stdout);
    }
    /* out of the format: refused with 0 */
    if (ss_encode_int16(frame, 0, buf, 0, 2) || ss_encode_int16(frame, 0, buf, 4097, 2)
        || ss_encode_int16(frame, 0, buf, 10, 9)) return 1;
    const uint8_t check[] = "123456789";
    return ss_crc16(check, 9) == 0x29B1 ? 0 : 2;
}
"""


def c_block() -> str:
    text = DOC.read_text()
    section = text[text.index("## A minimal C encoder") :]
    m = re.search(r"```c\n(.*?)```", section, re.S)
    assert m, "no C block in the encoder section"
    return m.group(1)


def expected_blocks():
    out = []
    for f in range(8):
        i = np.arange(300)
        a = (2048 + 1000 * ((i + 37 * f) % 7) - 3000).astype(np.int16)
        b = (-32768 + 97 * i + f).astype(np.int64).astype(np.int16)
        out.append(np.stack([a, b], axis=1))
    return out


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_the_documented_c_encoder_writes_frames_the_reader_decodes(tmp_path):
    src = tmp_path / "enc.c"
    src.write_text(c_block() + MAIN)
    exe = tmp_path / "enc"
    subprocess.run(
        [
            "cc",
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-O2",
            str(src),
            "-o",
            str(exe),
        ],
        check=True,
        capture_output=True,
    )
    run = subprocess.run([str(exe)], capture_output=True, check=False)
    assert run.returncode == 0, run.returncode
    r = FrameReader()
    frames = r.feed(run.stdout)
    blocks = expected_blocks()
    seqs = [(0xFFFFFFFD + k) & 0xFFFFFFFF for k in range(8)]
    assert [f.seq for f in frames] == [s for k, s in enumerate(seqs) if k != 5]
    for f, k in zip(frames, [0, 1, 2, 3, 4, 6, 7], strict=True):
        np.testing.assert_array_equal(f.data, blocks[k])
    assert r.stats.crc_errors == 0 and r.stats.header_errors == 0
    assert [(g.frames, g.samples) for g in r.stats.gaps] == [(1, 300)]
    # byte for byte what the host-side encoder writes
    assert run.stdout[: len(encode_frame(seqs[0], blocks[0]))] == encode_frame(seqs[0], blocks[0])
    assert crc16(b"123456789") == 0x29B1
