"""pythonfmu definition of the flexlink_slfm FMU: the shared slave with its model.

The runtime package is staged under the unique name flexlink_slfm_rt by `flexlink build`.
"""
from flexlink_slfm_rt.slfm import SLFM
from flexlink_slfm_rt.slave import FlexlinkSlave


class flexlink_slfm(FlexlinkSlave):
    model_class = SLFM
