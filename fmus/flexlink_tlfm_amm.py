"""pythonfmu definition of the flexlink_tlfm_amm FMU: the shared slave with its model.

The runtime package is staged under the unique name flexlink_tlfm_amm_rt by `flexlink build`.
"""
from flexlink_tlfm_amm_rt.amm import TLFMAmm
from flexlink_tlfm_amm_rt.slave import FlexlinkSlave


class flexlink_tlfm_amm(FlexlinkSlave):
    model_class = TLFMAmm
