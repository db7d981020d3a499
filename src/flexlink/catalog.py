"""The models this project ships: the one map, by FMU model identifier, that the builds, the
harness's reference solver and the tests read. Adding a model is one entry here."""
from __future__ import annotations

from dataclasses import dataclass

from .runtime.amm import TLFMAmm
from .runtime.model import Model
from .runtime.slfm import SLFM
from .runtime.tlfm_decoupled import TLFMDecoupled


@dataclass(frozen=True)
class Entry:
    """One model: its runtime class (whose interface every FMU variant of it has), the C
    files of its native variant (in native/models/, beside the shared framework) and the
    prefix of its harness cases (harness/<prefix>_pulse, ..._square)."""

    model: type[Model]
    native_sources: tuple[str, ...]
    case_prefix: str


CATALOG = {entry.model.interface.model_identifier: entry for entry in (
    Entry(SLFM, ("slfm.c",), "slfm"),
    Entry(TLFMDecoupled, ("tlfm_decoupled.c",), "tlfm_decoupled"),
    Entry(TLFMAmm, ("tlfm_amm.c",), "tlfm_amm"),
)}
MODELS = {identifier: entry.model for identifier, entry in CATALOG.items()}
