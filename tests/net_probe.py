"""Which local addresses a port is bound to, from the kernel's own tables.

``/proc/net/{tcp,udp}`` and their IPv6 twins list every socket's local address and port;
the tests that check what a server binds read them here, not what the programs print.
"""

from __future__ import annotations

import socket
from pathlib import Path

PROC = Path("/proc/net")


def _address(hex_addr: str) -> str:
    """``0100007F`` -> ``127.0.0.1``; a 32-digit IPv6 one -> its ``socket`` text."""
    raw = bytes.fromhex(hex_addr)
    if len(raw) == 4:
        return socket.inet_ntop(socket.AF_INET, raw[::-1])
    words = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
    return socket.inet_ntop(socket.AF_INET6, words)


def bound(port: int, proto: str) -> set[str]:
    """Local addresses of the sockets on ``port`` (TCP: listening ones only)."""
    out = set()
    for name in (proto, proto + "6"):
        path = PROC / name
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            f = line.split()
            addr, _, hex_port = f[1].partition(":")
            if int(hex_port, 16) == port and (proto != "tcp" or f[3] == "0A"):
                out.add(_address(addr))
    return out
