"""pythonfmu definition of the flexlink_tlfm_decoupled FMU: the shared slave with its model.

The runtime package is staged under the unique name flexlink_tlfm_decoupled_rt by `flexlink build`.
"""
from flexlink_tlfm_decoupled_rt.tlfm_decoupled import TLFMDecoupled
from flexlink_tlfm_decoupled_rt.slave import FlexlinkSlave


class flexlink_tlfm_decoupled(FlexlinkSlave):
    model_class = TLFMDecoupled
