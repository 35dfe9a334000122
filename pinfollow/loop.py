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

from .kinematics import TaskKinematics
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
    view = TaskKinematics(model, part, scenario.task)
    dt = scenario.dt
    n = scenario.n_steps
    m = scenario.task.dim
    rows = n + 1

    t_rec = np.arange(rows) * dt
    q_rec = np.empty((rows, model.nq))
    qdot_rec = np.zeros((rows, model.nv))
    x_rec = np.empty((rows, m))
    xdot_rec = np.empty((rows, m))
    vF_rec = np.empty((rows, m))
    xd_rec = np.empty((rows, m))

    leader.reset()
    follower.reset()
    q = np.array(scenario.q0, dtype=float)
    qdot = np.zeros(model.nv)
    lead, foll = part.leader_idx, part.follower_idx
    xdot_prev: np.ndarray | None = None
    for k in range(rows):
        t = t_rec[k]
        x_d = scenario.target_at(t)
        x, J = view.evaluate(q)
        qdot_L = leader.command(q, x_d, t)
        qdot[lead] = qdot_L
        if follower.knows_target:
            follower.set_target(x_d)
        qdot_F = follower.step(q, xdot_prev, dt, qdot)
        vF_rec[k] = follower.v_F  # the estimate used over this step (after its update)
        qdot[foll] = qdot_F
        xdot = J @ qdot[part.active_idx]
        q_rec[k], qdot_rec[k], x_rec[k], xdot_rec[k], xd_rec[k] = q, qdot, x, xdot, x_d
        if on_step is not None:
            on_step(k, float(t), q_rec[k])
        if k < n:
            q = pin.integrate(model, q, qdot * dt)
            xdot_prev = xdot

    return Trajectory(
        t=t_rec,
        q=q_rec,
        qdot=qdot_rec,
        x=x_rec,
        xdot=xdot_rec,
        v_F=vF_rec,
        x_d=xd_rec,
        q_names=coordinate_names(model, "q", tangent=False),
        qdot_names=coordinate_names(model, "qdot", tangent=True),
        axes=list(scenario.task.axes),
        info={"n_targets": len(scenario.targets), "target_duration": scenario.target_duration},
    )
