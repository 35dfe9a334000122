"""Errors of a run against a reference run: joint, task and null-space (figs. 2–3)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ...law.kinematics import TaskKinematics
from ...sim.metrics import joint_error, task_error


def reference_errors(traj: Any, reference: Any, scenario: Any) -> dict[str, float]:
    """Errors against a reference run [rad or m]: joint, task and null-space (figs. 2–3).

    ``nullspace_error`` = (1/T)∫‖N (q − q_ref)‖ dt with ``N = I − J⁺J`` the unweighted
    projector onto the null space of the task at ``q_ref`` (the part of the joint error
    that does not change the hand position; for the 1-D model ``|Δq_L − Δq_F|/√2``).
    """
    kin = TaskKinematics(scenario.robot.model, scenario.partition, scenario.task)
    act = scenario.partition.active_idx
    dq = (traj.q - reference.q)[:-1]
    total = 0.0
    for k in range(dq.shape[0]):
        J = kin.jacobian(reference.q[k])
        d = dq[k, act]
        total += float(np.linalg.norm(d - np.linalg.pinv(J) @ (J @ d)))
    return {
        "joint_error": joint_error(traj, reference),
        "task_error": task_error(traj, reference),
        "nullspace_error": total / max(dq.shape[0], 1),
    }
