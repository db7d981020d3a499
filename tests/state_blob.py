"""The native FMU state layout (version 1), read and written from its specification in
native/framework/state.c, with zlib's CRC-32: an independent codec for forging states."""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

MAGIC = b"FLXS"
HEADER = struct.Struct("<4sII64s48s")
COMMON = struct.Struct("<IddI")
VARIABLE = struct.Struct("<Id")


@dataclass
class Blob:
    magic: bytes
    version: int
    identifier: bytes
    guid: bytes
    phase: int
    time: float
    tolerance: float
    variables: list[list]   # [value reference, value]
    model: list[float]

    @classmethod
    def parse(cls, data: bytes) -> "Blob":
        magic, version, length, identifier, guid = HEADER.unpack_from(data, 0)
        assert length == len(data)
        assert struct.unpack_from("<I", data, len(data) - 4)[0] == zlib.crc32(data[:-4])
        offset = HEADER.size
        phase, time, tolerance, count = COMMON.unpack_from(data, offset)
        offset += COMMON.size
        variables = []
        for _ in range(count):
            variables.append(list(VARIABLE.unpack_from(data, offset)))
            offset += VARIABLE.size
        (n_model,) = struct.unpack_from("<I", data, offset)
        model = list(struct.unpack_from(f"<{n_model}d", data, offset + 4))
        assert offset + 4 + 8 * n_model + 4 == len(data)
        return cls(magic, version, identifier, guid, phase, time, tolerance, variables, model)

    def bytes(self, *, crc: bool = True) -> bytes:
        body = COMMON.pack(self.phase, self.time, self.tolerance, len(self.variables))
        body += b"".join(VARIABLE.pack(vr, value) for vr, value in self.variables)
        body += struct.pack("<I", len(self.model)) + struct.pack(f"<{len(self.model)}d", *self.model)
        length = HEADER.size + len(body) + 4
        data = HEADER.pack(self.magic, self.version, length, self.identifier, self.guid) + body
        return data + struct.pack("<I", zlib.crc32(data) if crc else zlib.crc32(data) ^ 1)

    def value(self, vr: int) -> float:
        return next(value for ref, value in self.variables if ref == vr)

    def set_value(self, vr: int, value: float) -> None:
        next(entry for entry in self.variables if entry[0] == vr)[1] = value
