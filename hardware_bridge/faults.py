"""Rehearsing failures on loopback: a fault-injecting UDP proxy and an emulator launcher.

:class:`FaultProxy` sits between host and target and can drop, duplicate, corrupt (one bit
flipped), truncate or hold back (reorder) chosen datagrams in either direction.
:class:`EmulatorProcess` starts ``python -m sstt_mj.cli rig-emulator`` and reads the
port it listens on. Both only ever use 127.0.0.1 and stop by themselves.
"""

from __future__ import annotations

import re
import select
import socket
import subprocess
import sys
import threading
import time
from collections import Counter

LOOPBACK = "127.0.0.1"
ACTIONS = ("pass", "drop", "dup", "corrupt", "truncate", "hold")


class FaultProxy(threading.Thread):
    """Forward datagrams host <-> target, with faults.

    The host talks to ``host_side`` (give the host this address as its peer), the target
    to ``target_side`` (give the target this address as its ``--peer``).

    Parameters
    ----------
    up, down : dict[int, str]
        Faults by datagram index (0-based) host -> target (``up``) and target -> host
        (``down``); actions in :data:`ACTIONS`. "hold" keeps a datagram back until
        ``hold_for`` later ones in that direction have passed (it then arrives late, after
        newer ones).
    max_s : float
        The proxy stops by itself after this long [s].
    """

    def __init__(self, up=None, down=None, hold_for: int = 3, max_s: float = 60.0):
        super().__init__(daemon=True)
        self.a = _udp()
        self.b = _udp()
        self.host_side, self.target_side = self.a.getsockname(), self.b.getsockname()
        self.target: tuple | None = None
        self.host: tuple | None = None
        self.faults = {"up": dict(up or {}), "down": dict(down or {})}
        self.hold_for, self.max_s = int(hold_for), float(max_s)
        self.counts: Counter = Counter()
        self._n = {"up": 0, "down": 0}
        self._held = {"up": [], "down": []}
        self._halt = threading.Event()

    def stop(self) -> None:
        self._halt.set()
        self.join(2.0)

    def run(self) -> None:
        t_end = time.monotonic() + self.max_s
        while not self._halt.is_set() and time.monotonic() < t_end:
            for sock in select.select([self.a, self.b], [], [], 0.05)[0]:
                data, addr = sock.recvfrom(4096)
                if sock is self.a:
                    self.host = self.host or addr
                    if addr == self.host and self.target:
                        self._forward("up", data, self.b, self.target)
                elif addr == self.target and self.host:
                    self._forward("down", data, self.a, self.host)
        self.a.close()
        self.b.close()

    def _forward(self, way: str, data: bytes, sock, to) -> None:
        i = self._n[way]
        self._n[way] += 1
        action = self.faults[way].get(i, "pass")
        self.counts[f"{way}_{action}"] += 1
        out = []
        if action == "pass":
            out = [data]
        elif action == "dup":
            out = [data, data]
        elif action == "corrupt":
            bad = bytearray(data)
            bad[len(bad) // 2] ^= 0x10
            out = [bytes(bad)]
        elif action == "truncate":
            out = [data[:-5]]
        elif action == "hold":
            self._held[way].append([self.hold_for, data])
        for d in out:
            sock.sendto(d, to)
        if action != "hold":
            for h in list(self._held[way]):
                h[0] -= 1
                if h[0] <= 0:
                    sock.sendto(h[1], to)
                    self._held[way].remove(h)


def _udp() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LOOPBACK, 0))
    return s


class EmulatorProcess:
    """``python -m sstt_mj.cli rig-emulator --peer PEER ARGS`` on loopback.

    ``address`` is where it listens (read from its first line of output).
    """

    def __init__(self, peer, args=(), start_timeout_s: float = 60.0):
        cmd = [sys.executable, "-m", "sstt_mj.cli", "rig-emulator",
               "--peer", f"{peer[0]}:{peer[1]}", "--bind", LOOPBACK, *map(str, args)]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True)
        timer = threading.Timer(start_timeout_s, self.proc.kill)
        timer.start()
        self.banner = self.proc.stdout.readline()
        timer.cancel()
        m = re.search(r"listening on ([\d.]+):(\d+)", self.banner)
        if not m:
            self.proc.kill()
            raise RuntimeError(f"the emulator did not start: {self.banner!r} "
                               f"{self.proc.stderr.read()}")
        self.address = (m.group(1), int(m.group(2)))

    def wait(self, timeout_s: float = 30.0):
        """``(exit code, stdout, stderr)``; kills it if it has not ended in time."""
        try:
            out, err = self.proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        return self.proc.returncode, out, err

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
