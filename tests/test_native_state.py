"""A native FMU refuses a serialised state whose header was altered to agree with a
truncated length, and keeps its own state (the C host covers plain truncation)."""
from __future__ import annotations

import ctypes
import struct

import numpy as np
import pytest
from fmi_session import FmuSession
from fmpy.fmi1 import FMICallException

# fmi2.c's StateHeader: char identifier[64], char guid[48], unsigned long size
SIZE_OFFSET = 64 + 48
SIZE_FORMAT = "=L" if ctypes.sizeof(ctypes.c_ulong) == 4 else "=Q"


@pytest.fixture
def slfm(native_fmus):
    session = FmuSession(native_fmus["flexlink_slfm"], "state")
    yield session
    session.close()


def test_state_with_a_header_forged_to_a_short_length_is_refused(slfm):
    slfm.initialize()
    slfm.step(1e-3, {"V_m": 1.0})
    before = slfm.get("theta", "theta_dot")
    blob = bytes(slfm.slave.serializeFMUstate(slfm.slave.getFMUstate()))
    assert struct.unpack_from(SIZE_FORMAT, blob, SIZE_OFFSET)[0] == len(blob)
    short = bytearray(blob[:-8])
    struct.pack_into(SIZE_FORMAT, short, SIZE_OFFSET, len(short))
    with pytest.raises(FMICallException) as refused:
        slfm.slave.deSerializeFMUstate(bytes(short))
    assert refused.value.status == 3
    assert any(f"has {len(short)} bytes" in m and f"state has {len(blob)}" in m for m in slfm.errors())
    np.testing.assert_array_equal(slfm.get("theta", "theta_dot"), before)
