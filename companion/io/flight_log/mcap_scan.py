"""A tolerant, forward-only MCAP scan: every complete record up to the first damaged one.

A log whose writer was killed has no summary and no footer, and may end inside a chunk. This scan
reads records in file order (the order the app wrote them), descends into chunks, and stops at the
first record that is cut short or malformed, saying where. Record layouts follow the MCAP
specification (opcode u8, length u64, content; little-endian; strings and byte arrays u32-prefixed).
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from rosbags.rosbag2.errors import ReaderError

if sys.version_info >= (3, 14):  # pragma: no cover
    from compression.zstd import ZstdError
else:
    from backports.zstd import ZstdError
from rosbags.rosbag2.storage_mcap import decompress

__all__ = ["McapChannel", "McapMessage", "McapScan"]

MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_OP_DATA_END = 0x0F
_MAX_RECORD = 1 << 31


@dataclass(frozen=True, slots=True)
class McapChannel:
    id: int
    topic: str
    schema_name: str
    message_encoding: str
    schema_text: str = ""
    """The schema's definition as written (``ros2msg`` text for rosbag2 logs); "" when unknown."""


@dataclass(frozen=True, slots=True)
class McapMessage:
    channel: McapChannel
    log_time_ns: int
    data: bytes


class _CutError(Exception):
    """A record is cut short or malformed."""


class _Buf:
    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise _CutError(f"field of {n} bytes runs past the end of its record")
        out = self.data[self.pos : self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return int(struct.unpack("<H", self.take(2))[0])

    def u32(self) -> int:
        return int(struct.unpack("<I", self.take(4))[0])

    def u64(self) -> int:
        return int(struct.unpack("<Q", self.take(8))[0])

    def string(self) -> str:
        return self.take(self.u32()).decode("utf-8", errors="replace")


@dataclass
class McapScan:
    """Scan ``path``; iterate :meth:`messages`. After iteration, ``problem`` says why it stopped early
    (None for a complete file) and ``complete`` whether the data-end/footer was reached."""

    path: Path
    schemas: dict[int, str] = field(default_factory=dict)
    schema_texts: dict[int, str] = field(default_factory=dict)
    channels: dict[int, McapChannel] = field(default_factory=dict)
    problem: str | None = None
    complete: bool = False
    bytes_read: int = 0
    file_size: int = 0

    def messages(self) -> Iterator[McapMessage]:
        try:
            bio = self.path.open("rb")
        except OSError as err:
            self.problem = f"cannot open: {err.strerror or err}"
            return
        with bio:
            self.file_size = self.path.stat().st_size
            magic = bio.read(8)
            if magic != MAGIC:
                self.problem = "not an MCAP file (bad magic)" if magic else "file is empty"
                return
            yield from self._records(bio)

    def _records(self, bio: BinaryIO) -> Iterator[McapMessage]:
        while True:
            start = bio.tell()
            head = bio.read(9)
            if not head:
                self.problem = "file ends without a data-end record or footer (writer did not close it)"
                return
            if len(head) < 9:
                self.problem = (
                    f"file ends inside a record header at byte {start} of {self.file_size}: cut short"
                )
                return
            op, length = head[0], int(struct.unpack("<Q", head[1:])[0])
            if length > _MAX_RECORD or start + 9 + length > self.file_size:
                self.problem = (
                    f"record at byte {start} (opcode 0x{op:02x}, {length} bytes) runs past the end of "
                    f"the file ({self.file_size} bytes): cut short"
                )
                return
            if op in (_OP_DATA_END, _OP_FOOTER):
                self.complete = True
                self.bytes_read = start
                return
            content = bio.read(length)
            try:
                yield from self._record(op, content)
            except _CutError as err:
                self.problem = f"malformed record at byte {start} (opcode 0x{op:02x}): {err}"
                return
            self.bytes_read = bio.tell()

    def _record(self, op: int, content: bytes, *, nested: bool = False) -> Iterator[McapMessage]:
        b = _Buf(content)
        if op == _OP_SCHEMA:
            sid = b.u16()
            self.schemas[sid] = b.string()
            _encoding = b.string()
            self.schema_texts[sid] = b.take(b.u32()).decode("utf-8", errors="replace")
        elif op == _OP_CHANNEL:
            cid, sid = b.u16(), b.u16()
            topic, encoding = b.string(), b.string()
            name, text = self.schemas.get(sid, ""), self.schema_texts.get(sid, "")
            self.channels[cid] = McapChannel(cid, topic, name, encoding, text)
        elif op == _OP_MESSAGE:
            cid, _seq, log_time = b.u16(), b.u32(), b.u64()
            _publish = b.u64()
            channel = self.channels.get(cid)
            if channel is None:
                raise _CutError(f"message on undeclared channel {cid}")
            yield McapMessage(channel, log_time, content[b.pos :])
        elif op == _OP_CHUNK and not nested:
            _start, _end, size, crc = b.u64(), b.u64(), b.u64(), b.u32()
            compression = b.string()
            data = b.take(b.u64())
            try:
                raw = decompress(data, compression, size, crc)
            except (ReaderError, ZstdError, RuntimeError, ValueError, OSError) as err:  # lz4: RuntimeError
                raise _CutError(f"chunk does not decompress: {err}") from err
            inner = _Buf(raw)
            while inner.pos < len(raw):
                iop = inner.take(1)[0]
                ilen = inner.u64()
                yield from self._record(iop, inner.take(ilen), nested=True)
        elif op == _OP_CHUNK:
            raise _CutError("nested chunk")
