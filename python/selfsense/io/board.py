"""The serial frame format of a self-sensing board, its reader and a reference sender.

Frame layout (little-endian), documented for firmware in ``docs/serial-protocol.md``::

    offset  size  field
    0       2     sync: 0xA5 0x5A
    2       1     version: 1
    3       1     kind: 1 = int16 ADC codes, 2 = uint16 ADC codes, 3 = float32 values
    4       1     channels: 1..8
    5       1     reserved: 0
    6       4     seq: frame sequence number (uint32, +1 per frame, wraps at 2**32)
    10      2     count: samples per channel, 1..4096
    12      n     payload: count x channels samples, interleaved (frame-major)
    12 + n  2     CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of bytes 2 .. 12 + n

The reader survives dropped and corrupted bytes: it hunts for the sync word, checks the
header's fields and the CRC, and on any failure discards one byte and hunts again. Missing
frames show up as jumps in ``seq`` and are reported as gaps (with the number of samples
lost), so a caller can restart its detector at the right absolute sample index.
"""

from __future__ import annotations

import binascii
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from selfsense.errors import ParameterTypeError, ShapeError

SYNC = b"\xa5\x5a"
VERSION = 1
KINDS: dict[int, np.dtype] = {1: np.dtype("<i2"), 2: np.dtype("<u2"), 3: np.dtype("<f4")}
MAX_CHANNELS = 8
MAX_COUNT = 4096
_HEADER = struct.Struct("<2sBBBBIH")  # sync, version, kind, channels, reserved, seq, count
HEADER_SIZE = _HEADER.size  # 12
CRC_SIZE = 2


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor).

    Parameters
    ----------
    data : bytes
        Bytes to check.

    Returns
    -------
    int
        The CRC; ``crc16(b"123456789") == 0x29B1``.
    """
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    """One decoded frame.

    Attributes
    ----------
    seq : int
        Frame sequence number.
    kind : int
        Payload kind (1 int16 codes, 2 uint16 codes, 3 float32 values).
    data : ndarray
        Samples shaped ``(count, channels)``.
    """

    seq: int
    kind: int
    data: np.ndarray


def _kind_for(dtype: np.dtype) -> int:
    for k, dt in KINDS.items():
        if np.dtype(dtype).newbyteorder("<") == dt:
            return k
    raise ParameterTypeError(
        f"data: dtype {np.dtype(dtype)} cannot be framed; use int16, uint16 or float32",
        parameter="data",
        value=np.dtype(dtype),
    )


def encode_frame(seq: int, data: np.ndarray) -> bytes:
    """Encode one frame (the reference sender's side; firmware does the same in C).

    Parameters
    ----------
    seq : int
        Sequence number (taken modulo 2**32).
    data : ndarray
        Samples shaped ``(count, channels)`` (or ``(count,)`` for one channel) of dtype
        int16, uint16 or float32; ``1 <= count <= 4096``, ``1 <= channels <= 8``.

    Returns
    -------
    bytes
        The frame, sync word to CRC.
    """
    a = np.asarray(data)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ShapeError(
            f"data must be shaped (count, channels), got {a.ndim} dimensions", parameter="data"
        )
    count, channels = a.shape
    if not 1 <= count <= MAX_COUNT:
        raise ShapeError(
            f"data: count = {count} samples per channel is out of range 1..{MAX_COUNT}",
            parameter="data",
            value=count,
        )
    if not 1 <= channels <= MAX_CHANNELS:
        raise ShapeError(
            f"data: channels = {channels} is out of range 1..{MAX_CHANNELS}",
            parameter="data",
            value=channels,
        )
    kind = _kind_for(a.dtype)
    payload = np.ascontiguousarray(a, dtype=KINDS[kind]).tobytes()
    head = _HEADER.pack(SYNC, VERSION, kind, channels, 0, seq & 0xFFFFFFFF, count)
    body = head[2:] + payload
    return head[:2] + body + struct.pack("<H", crc16(body))


@dataclass
class Gap:
    """Frames missing between two received frames.

    Attributes
    ----------
    after_seq : int
        Sequence number of the last frame before the gap.
    frames : int
        Number of frames lost.
    samples : int
        Samples per channel lost (frames x the count of the frame after the gap).
    """

    after_seq: int
    frames: int
    samples: int


@dataclass
class ReaderStats:
    """Counters of a :class:`FrameReader`."""

    frames: int = 0
    crc_errors: int = 0
    header_errors: int = 0
    bytes_skipped: int = 0
    gaps: list[Gap] = field(default_factory=list)

    @property
    def frames_lost(self) -> int:
        """Total frames lost in gaps."""
        return sum(g.frames for g in self.gaps)


class FrameReader:
    """Incremental, resynchronising decoder of the board's frame stream.

    Feed it bytes as they arrive (any split); it returns the complete, CRC-checked frames
    and keeps what is left for the next call. ``stats`` counts CRC and header errors,
    skipped bytes and gaps in the sequence numbers.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._last_seq: int | None = None
        self.stats = ReaderStats()

    def feed(self, chunk: bytes) -> list[Frame]:
        """Add received bytes; return the frames completed by them.

        Parameters
        ----------
        chunk : bytes
            Bytes from the port (any length, including 0).

        Returns
        -------
        list of Frame
            Decoded frames in arrival order.
        """
        self._buf += chunk
        out: list[Frame] = []
        buf = self._buf
        while True:
            i = buf.find(SYNC)
            if i < 0:
                # keep a trailing 0xA5: it may be the first half of a sync word
                keep = 1 if buf[-1:] == SYNC[:1] else 0
                self.stats.bytes_skipped += len(buf) - keep
                del buf[: len(buf) - keep]
                break
            if i:
                self.stats.bytes_skipped += i
                del buf[:i]
            if len(buf) < HEADER_SIZE:
                break
            _, ver, kind, ch, _res, seq, count = _HEADER.unpack_from(buf)
            if (
                ver != VERSION
                or kind not in KINDS
                or not 1 <= ch <= MAX_CHANNELS
                or not 1 <= count <= MAX_COUNT
            ):
                self.stats.header_errors += 1
                self.stats.bytes_skipped += 1
                del buf[:1]
                continue
            size = HEADER_SIZE + count * ch * KINDS[kind].itemsize + CRC_SIZE
            if len(buf) < size:
                break
            body = bytes(buf[2 : size - CRC_SIZE])
            (crc,) = struct.unpack_from("<H", buf, size - CRC_SIZE)
            if crc != crc16(body):
                self.stats.crc_errors += 1
                self.stats.bytes_skipped += 1
                del buf[:1]
                continue
            data = (
                np.frombuffer(body, dtype=KINDS[kind], offset=HEADER_SIZE - 2)
                .reshape(count, ch)
                .copy()
            )
            del buf[:size]
            if self._last_seq is not None:
                lost = (seq - self._last_seq - 1) & 0xFFFFFFFF
                if lost:
                    self.stats.gaps.append(Gap(self._last_seq, lost, lost * count))
            self._last_seq = seq
            self.stats.frames += 1
            out.append(Frame(seq, kind, data))
        return out

    def read(self, stream, size: int = 4096) -> Iterator[Frame]:
        """Decode frames from a byte stream (a pyserial ``Serial``, a file, a socket file).

        Parameters
        ----------
        stream : object with ``read(n) -> bytes``
            The source; iteration stops when it returns no bytes (end of file, or a
            serial port's read timeout).
        size : int
            Bytes per read.

        Yields
        ------
        Frame
            Decoded frames.
        """
        while True:
            chunk = stream.read(size)
            if not chunk:
                return
            yield from self.feed(chunk)


def open_port(port: str, baudrate: int = 2_000_000, timeout: float = 0.5):
    """Open a serial port with pyserial (installed with the ``serial`` extra).

    Parameters
    ----------
    port : str
        Device, e.g. ``/dev/ttyACM0`` (a Teensy's USB serial ignores ``baudrate``).
    baudrate : int
        Line rate, bit/s.
    timeout : float
        Read timeout, s: a read that sees no byte for this long ends iteration.

    Returns
    -------
    serial.Serial
        The open port.
    """
    try:
        import serial
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("reading a board needs pyserial: pip install 'selfsense[serial]'") from e
    return serial.Serial(port, baudrate=baudrate, timeout=timeout)
