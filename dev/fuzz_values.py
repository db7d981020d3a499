"""What the fuzzer feeds the FMUs: value, step-size and parameter classes, and state-blob
mutations. Each class is labelled, so the oracle knows which answer it may accept."""
from __future__ import annotations

import struct
import zlib

from hypothesis import strategies as st

NON_FINITE = (float("nan"), float("inf"), float("-inf"))
HUGE_AND_TINY = (1e300, -1e300, 1.7976931348623157e308, 1e-300, -1e-300, 5e-324, 1e200, 1e-200)

# Input values: ("moderate", v) may be held through a step that must then succeed.
inputs = st.one_of(
    st.tuples(st.just("moderate"), st.floats(-0.2, 0.2)),
    st.tuples(st.just("large"), st.sampled_from((10.0, -10.0, 1e3, -1e6))),
    st.tuples(st.just("extreme"), st.sampled_from(HUGE_AND_TINY)),
    st.tuples(st.just("non-finite"), st.sampled_from(NON_FINITE)),
)

# Communication step sizes, by class: only "normal" steps of a benign instance must succeed.
step_sizes = st.one_of(
    st.tuples(st.just("normal"), st.floats(1e-6, 0.1)),
    st.tuples(st.just("normal"), st.sampled_from((1e-3, 1e-2))),
    st.tuples(st.just("tiny"), st.sampled_from((1e-14, 1e-13, 2e-13, 1e-300, 5e-324))),
    st.tuples(st.just("long"), st.sampled_from((1.0, 10.0, 1e3))),
    st.tuples(st.just("huge"), st.sampled_from((1e6, 1e100, 1e305, 1e306, 1e308))),
    st.tuples(st.just("refused"), st.sampled_from((0.0, -0.0, -1e-3, -1e305, *NON_FINITE))),
)

# currentCommunicationPoint relative to the FMU time: ("exact", 0) is what a master sends.
time_offsets = st.one_of(
    st.just(("exact", 0.0)), st.just(("exact", 0.0)), st.just(("exact", 0.0)),
    st.tuples(st.just("rounding"), st.sampled_from((1e-12, -1e-12))),
    st.tuples(st.just("mismatch"), st.sampled_from((1e-3, -1.0, 1e300, *NON_FINITE))),
)

SPECIAL_INTS = (-1, 0, 3, 5, 1000, 10**6, 0xFFFF, 2**31 - 1, -(2**31))
SPECIAL_DOUBLES = (*NON_FINITE, *HUGE_AND_TINY, -1.0, 0.0, 1e6, 2.0**31)


def parameter_values(variable) -> st.SearchStrategy:
    """(class, value) for one parameter: "default" and "plausible" values keep the model
    usable; "edge" values may be refused; "invalid" ones (outside min/max) must be."""
    if variable.type == "Integer":
        plausible = (st.sampled_from((1, 2, 3)) if variable.max is not None
                     else st.sampled_from((1000, 100000)))
        return st.one_of(st.just(("default", int(variable.start))), st.tuples(st.just("plausible"), plausible),
                         st.tuples(st.just("edge"), st.sampled_from(SPECIAL_INTS)))
    start = float(variable.start)
    if variable.name.endswith("_start"):
        scale = 0.01 if variable.name.startswith("delta") else 1.0
        plausible = st.floats(-scale, scale)
    else:
        plausible = st.floats(0.5, 2.0).map(lambda f: start * f)
    return st.one_of(st.just(("default", start)), st.tuples(st.just("plausible"), plausible),
                     st.tuples(st.just("edge"), st.sampled_from((0.0, -start or -1.0, *HUGE_AND_TINY,
                                                                 1e-3 * start))),
                     st.tuples(st.just("non-finite"), st.sampled_from(NON_FINITE)))


# --- state-blob mutations ----------------------------------------------------------------

mutations = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 2**20)),
    st.tuples(st.just("truncate"), st.integers(0, 2**20)),
    st.tuples(st.just("extend"), st.binary(min_size=1, max_size=64)),
    st.tuples(st.just("int"), st.integers(0, 2**20), st.sampled_from(SPECIAL_INTS)),
    st.tuples(st.just("double"), st.integers(0, 2**20), st.sampled_from(SPECIAL_DOUBLES)),
    st.tuples(st.just("int-from-end"), st.integers(1, 64), st.sampled_from(SPECIAL_INTS)),
    st.tuples(st.just("zero"), st.integers(0, 2**20), st.integers(1, 256)),
)


def mutate(blob: bytes, mutation: tuple) -> bytes:
    """The blob with one mutation applied; integer and double splices land on 4-byte
    boundaries, where the fields of a C struct are."""
    kind, *args = mutation
    data = bytearray(blob)
    if not data:
        return bytes(data) + b"\x00"
    if kind == "flip":
        bit = args[0] % (8 * len(data))
        data[bit // 8] ^= 1 << (bit % 8)
    elif kind == "truncate":
        del data[args[0] % len(data):]
    elif kind == "extend":
        data += args[0]
    elif kind in ("int", "double", "int-from-end"):
        packed = struct.pack("<d", args[1]) if kind == "double" else struct.pack("<i", args[1])
        limit = max(len(data) - len(packed), 0)
        offset = (len(data) - 4 * args[0] if kind == "int-from-end" else args[0]) % (limit + 1)
        offset -= offset % 4
        data[offset:offset + len(packed)] = packed
    elif kind == "zero":
        offset = args[0] % len(data)
        data[offset:offset + args[1]] = bytes(min(args[1], len(data) - offset))
    return bytes(data)


def crc_position(blob: bytes) -> tuple[int, str] | None:
    """Where a CRC-32 over the rest of the blob sits, if the format has one: (offset, how).
    The fuzzer re-seals a mutated blob with it, so that a state's field validation is
    tested, not only its checksum."""
    for offset in range(0, len(blob) - 3, 4):
        stored = blob[offset:offset + 4]
        for how, covered in (("before", blob[:offset]), ("after", blob[offset + 4:]),
                             ("zeroed", blob[:offset] + bytes(4) + blob[offset + 4:])):
            if struct.pack("<I", zlib.crc32(covered)) == stored:
                return offset, how
    return None


def reseal(blob: bytes, position: tuple[int, str] | None) -> bytes:
    if position is None or len(blob) < position[0] + 4:
        return blob
    offset, how = position
    covered = {"before": blob[:offset], "after": blob[offset + 4:],
               "zeroed": blob[:offset] + bytes(4) + blob[offset + 4:]}[how]
    return blob[:offset] + struct.pack("<I", zlib.crc32(covered)) + blob[offset + 4:]
