"""A WebSocket client on a bare socket, for tests and benchmarks of what a
server does with a client that stops reading (``websockets``' own clients
read in the background, so they never stop)."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
from typing import Any

import numpy as np


class RawClient:
    """A WebSocket client on a bare socket: it sends masked text frames and
    reads only when told to, so it can stop reading altogether (a client
    whose app hangs). ``rcvbuf`` shrinks what the kernel takes for it."""

    def __init__(self, port: int, rcvbuf: int = 4096, path: str = "/") -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.connect(("127.0.0.1", port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.sock.recv(1)
        #: the handshake's status line (b"HTTP/1.1 101 Switching Protocols")
        self.status = head.split(b"\r\n")[0]

    def send(self, obj: Any) -> None:
        payload = obj.encode() if isinstance(obj, str) else json.dumps(obj).encode()
        n = len(payload)
        if n < 126:
            head = bytes([0x81, 0x80 | n])
        elif n < 65536:
            head = bytes([0x81, 0x80 | 126]) + struct.pack(">H", n)
        else:
            head = bytes([0x81, 0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        self.sock.sendall(head + mask + _masked(payload, mask))

    def close(self) -> None:
        self.sock.close()


def _masked(payload: bytes, mask: bytes) -> bytes:
    """A client frame's payload, masked (RFC 6455, 5.3)."""
    m = np.frombuffer(mask * (len(payload) // 4 + 1), dtype=np.uint8)[: len(payload)]
    return (np.frombuffer(payload, dtype=np.uint8) ^ m).tobytes()
