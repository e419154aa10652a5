"""The host's cycle log: one record per cycle, written in CRC-checked blocks as it runs.

File layout::

    b"SSTTLOG1\\n"
    one line of JSON: {"columns": [...], "block_cycles": K, ...}   (then b"\\n")
    blocks: b"BLK1", uint32 n_records, uint32 CRC32 of the records, n_records * ncols float64

Records are buffered in memory and written as one block (a single ``os.write``) every
``block_cycles`` cycles, and once more when the log is closed. A crash or a SIGKILL loses at
most the block being buffered (``block_cycles`` cycles; 100 cycles = 0.1 s at 1 kHz);
:func:`read_log` returns every complete block and ignores a torn one at the end. Writes go
to the operating system's page cache (no ``fsync``): they survive the process, not a power
cut.
"""

from __future__ import annotations

import json
import os
import struct
import zlib

import numpy as np

FILE_MAGIC = b"SSTTLOG1\n"
BLOCK = struct.Struct("<4sII")
BLOCK_MAGIC = b"BLK1"


class CycleLog:
    """Append-only cycle log.

    Parameters
    ----------
    path : path-like
    columns : sequence of str
        Names of the float64 values of a record (units in the names).
    block_cycles : int
        Records per block (flushed together).
    meta : dict
        Anything JSON-serialisable to keep in the header.
    """

    def __init__(self, path, columns, block_cycles: int = 100, meta: dict | None = None):
        self.path, self.columns = os.fspath(path), tuple(columns)
        self.block_cycles = int(block_cycles)
        self._buf = np.zeros((self.block_cycles, len(self.columns)))
        self._n = 0
        self.records = 0
        header = {"columns": self.columns, "block_cycles": self.block_cycles, **(meta or {})}
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.write(self._fd, FILE_MAGIC + json.dumps(header).encode() + b"\n")

    def append(self, row) -> None:
        self._buf[self._n] = row
        self._n += 1
        self.records += 1
        if self._n == self.block_cycles:
            self.flush()

    def flush(self) -> None:
        if self._n and self._fd is not None:
            data = self._buf[:self._n].astype("<f8").tobytes()
            os.write(self._fd, BLOCK.pack(BLOCK_MAGIC, self._n, zlib.crc32(data)) + data)
            self._n = 0

    def close(self) -> None:
        if self._fd is not None:
            self.flush()
            os.close(self._fd)
            self._fd = None


def read_log(path):
    """``(header, columns, info)``: the header dict, ``{name: ndarray}`` of every record in
    complete blocks, and ``info`` (``blocks``, ``records``, ``torn_tail_bytes``)."""
    raw = open(path, "rb").read()
    if not raw.startswith(FILE_MAGIC):
        raise ValueError(f"{path}: not an sstt cycle log")
    end = raw.index(b"\n", len(FILE_MAGIC))
    header = json.loads(raw[len(FILE_MAGIC):end])
    ncol = len(header["columns"])
    pos, chunks, blocks = end + 1, [], 0
    while pos + BLOCK.size <= len(raw):
        magic, n, crc = BLOCK.unpack_from(raw, pos)
        data = raw[pos + BLOCK.size: pos + BLOCK.size + 8 * n * ncol]
        if magic != BLOCK_MAGIC or len(data) != 8 * n * ncol or zlib.crc32(data) != crc:
            break
        chunks.append(np.frombuffer(data, "<f8").reshape(n, ncol))
        pos += BLOCK.size + len(data)
        blocks += 1
    table = np.vstack(chunks) if chunks else np.zeros((0, ncol))
    cols = {name: table[:, j].copy() for j, name in enumerate(header["columns"])}
    return header, cols, {"blocks": blocks, "records": len(table),
                          "torn_tail_bytes": len(raw) - pos}
