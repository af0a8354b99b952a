"""Recordings on disk and a real board over a serial port.

* :mod:`selfsense.io.recording`: the recording format (chunked NPZ or CSV with metadata),
  streaming write and read, MATLAB ``.mat`` import.
* :mod:`selfsense.io.board`: the binary frame format a microcontroller board streams ADC
  codes (or capacitance) in, a resynchronising reader and a reference sender.
"""

from selfsense.io.board import Frame, FrameReader, encode_frame
from selfsense.io.recording import (
    Recording,
    RecordingError,
    RecordingWriter,
    from_mat,
    iter_chunks,
    load,
)

__all__ = [
    "Frame",
    "FrameReader",
    "Recording",
    "RecordingError",
    "RecordingWriter",
    "encode_frame",
    "from_mat",
    "iter_chunks",
    "load",
]
