"""The models this project ships, by FMU model identifier, and how an FMU is recognised as
one of them."""
import re

from .runtime.amm import TLFMAmm
from .runtime.slfm import SLFM
from .runtime.tlfm_decoupled import TLFMDecoupled

MODELS = {model.interface.model_identifier: model for model in (SLFM, TLFMDecoupled, TLFMAmm)}

GENERATION_TOOL_PREFIX = "flexlink-fmu"  # the generationTool of both of our backends


def identifier_matches(identifier: str | None, model: str) -> bool:
    if identifier is None:
        return False
    return identifier == model or re.fullmatch(re.escape(model) + r"_[A-Za-z0-9]+", identifier) is not None


def our_model(identifier: str, generation_tool: str | None) -> str | None:
    """Our model identifier when this project built the FMU, else None."""
    if not (generation_tool or "").startswith(GENERATION_TOOL_PREFIX):
        return None
    return next((m for m in MODELS if identifier_matches(identifier, m)), None)
