"""The models this project ships, by FMU model identifier."""
from .runtime.amm import TLFMAmm
from .runtime.slfm import SLFM
from .runtime.tlfm_decoupled import TLFMDecoupled

MODELS = {model.interface.model_identifier: model for model in (SLFM, TLFMDecoupled, TLFMAmm)}
