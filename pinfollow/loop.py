"""The kinematic loop (SPEC "Discretisation"): observe, command, integrate, record.

At step ``k`` (``t_k = k·dt``)::

    q̇_k     = [leader(q_k, x_d);  follower(q_k, v_F,k)]
    ẋ_k     = J(q_k) q̇_k                     # what the follower observes
    q_{k+1} = integrate(q_k, q̇_k · dt)        # pin.integrate
    v_F,k+1 = v_F,k − dt · α · (v_F,k − ẋ_k)   # inside follower.step at tick k+1

The follower is driven through its real-time method ``step(q, xdot, dt)``, which at
tick ``k`` receives ``ẋ_{k−1}``: it commands with the estimate built from the velocity it
observed during the previous step.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .scenario import Scenario
from .trajectory import Trajectory, coordinate_names

#: ``on_step(k, t, q)``: called after each recorded step (a live viewer, a progress bar).
StepCallback = Callable[[int, float, np.ndarray], None]


def simulate(scenario: Scenario, on_step: StepCallback | None = None) -> Trajectory:
    """Run a scenario and record its trajectory.

    ``n = round(duration/dt)`` steps are integrated; ``n + 1`` rows are recorded, the last
    one the final state (with the command the agents would give there), so the record
    spans ``t = 0 … duration``.

    Args:
        scenario: What to run.
        on_step: Optional callback after each row is recorded.

    Returns:
        The recorded trajectory.
    """
    model = scenario.robot.model
    part = scenario.partition
    leader, follower = scenario.leader, scenario.follower
    data = model.createData()
    frame_id, rows = scenario.task.frame_id, scenario.task.axis_index
    dt = scenario.dt
    n = scenario.n_steps
    m = scenario.task.dim
    n_rows = n + 1

    t_rec = np.arange(n_rows) * dt
    q_rec = np.empty((n_rows, model.nq))
    qdot_rec = np.zeros((n_rows, model.nv))
    pos_rec = np.empty((n_rows, 3))  # the frame's world position; the task keeps `rows`
    vel_rec = np.empty((n_rows, 3))  # its linear velocity J6[:3] q̇
    vF_rec = np.empty((n_rows, m))
    xd_rec = np.stack([scenario.target_at(t) for t in t_rec]) if n_rows else np.empty((0, m))

    leader.reset()
    follower.reset()
    q = np.array(scenario.q0, dtype=float)
    lead, foll = part.leader_idx, part.follower_idx
    informed = follower.knows_target
    xdot_prev: np.ndarray | None = None
    for k in range(n_rows):
        qdot = qdot_rec[k]  # filled in place: the leader's, then the follower's coordinates
        x_d = xd_rec[k]
        J6 = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
        pos_rec[k] = data.oMf[frame_id].translation
        qdot[lead] = leader.command(q, x_d, t_rec[k])
        if informed:
            follower.set_target(x_d)
        qdot[foll] = follower.step(q, xdot_prev, dt, qdot)
        vF_rec[k] = follower.v_F  # the estimate used over this step (after its update)
        np.dot(J6[:3], qdot, out=vel_rec[k])  # qdot is zero on joints that do not move
        q_rec[k] = q
        if on_step is not None:
            on_step(k, float(t_rec[k]), q_rec[k])
        if k < n:
            q = pin.integrate(model, q, qdot * dt)
            xdot_prev = vel_rec[k, rows]

    return Trajectory(
        t=t_rec,
        q=q_rec,
        qdot=qdot_rec,
        x=pos_rec[:, rows],
        xdot=vel_rec[:, rows],
        v_F=vF_rec,
        x_d=xd_rec,
        q_names=coordinate_names(model, "q", tangent=False),
        qdot_names=coordinate_names(model, "qdot", tangent=True),
        axes=list(scenario.task.axes),
        info={"n_targets": len(scenario.targets), "target_duration": scenario.target_duration},
    )
