"""The closed-loop metrics of a harness case: each joint's (flexlink.closed_loop's
joint_metrics) from the recorded signals of a run or of the reference, the move being the
one the case's controller parameters describe."""
from __future__ import annotations

import numpy as np

from ..closed_loop import LoopMetrics, joint_metrics, law_of
from .control_laws import setpoint


def recorded_signals(loop) -> list[str]:
    """What a closed-loop run records: every plant output, then the controller's outputs."""
    from ..catalog import MODELS
    return [v.name for v in MODELS[loop.plant].interface.outputs] + list(law_of(loop.controller).outputs)


def case_metrics(loop, table: np.ndarray) -> list[LoopMetrics]:
    """Every joint's metrics from a table holding the recorded signals (a run or the
    reference); the move is the one the case's controller parameters describe."""
    law = law_of(loop.controller)
    values = loop.controller_values()
    t = np.asarray(table["time"], dtype=float)
    metrics = []
    for joint in law.joints:
        move = setpoint(values, joint)
        column = lambda name: np.asarray(table[name], dtype=float)
        metrics.append(joint_metrics(joint.measurement("theta"), t, column(joint.measurement("theta")),
                                     column(joint.measurement("alpha")), column(joint.control),
                                     column(joint.reference_output), move.initial, move.final, move.time,
                                     loop.settling_band))
    return metrics


def compared_metrics(loop, run: np.ndarray, reference: np.ndarray) -> list[tuple[LoopMetrics, LoopMetrics]]:
    """(run, reference) metrics per joint."""
    return list(zip(case_metrics(loop, run), case_metrics(loop, reference)))
