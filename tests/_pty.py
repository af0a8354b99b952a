"""Run ``selfsense estimate --serial`` on a pseudo-terminal fed with a byte stream, the
way a board would send it: in small writes, starting once the command has opened the
port (pyserial flushes the input buffer when it opens it, so earlier bytes would be
lost)."""

from __future__ import annotations

import os
import threading
import time
from unittest import mock


def run_serial(stream: bytes, argv: list[str], step: int = 512, delay: float = 0.05) -> int:
    """Exit code of ``selfsense estimate --serial PTY *argv`` with ``stream`` sent."""
    import tty

    import selfsense.io.board as board_io
    from selfsense.cli import main

    master, slave = os.openpty()
    tty.setraw(slave)
    opened = threading.Event()
    real_open = board_io.open_port

    def open_and_signal(*a, **kw):
        port = real_open(*a, **kw)
        opened.set()
        return port

    def send():
        if not opened.wait(30):
            return
        time.sleep(delay)
        for i in range(0, len(stream), step):
            os.write(master, stream[i : i + step])

    sender = threading.Thread(target=send)
    sender.start()
    try:
        with mock.patch.object(board_io, "open_port", open_and_signal):
            return main(["estimate", "--serial", os.ttyname(slave), *argv])
    finally:
        opened.set()
        sender.join()
        os.close(master)
        os.close(slave)
