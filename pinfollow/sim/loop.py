"""The kinematic loop (docs/method.md, "Discretisation"): observe, command, integrate, record.

At step ``k`` (``t_k = k·dt``)::

    q̇_k     = [leader(q_k, x_d);  follower(q_k, v_F,k)]
    ẋ_k     = J(q_k) q̇_k                     # what the follower observes
    q_{k+1} = integrate(q_k, q̇_k · dt)        # pin.integrate
    v_F,k+1 = v_F,k − dt · α · (v_F,k − ẋ_k)   # inside follower.step at tick k+1

The follower is driven through the scenario's controller (``scenario.controller``: the
follower behind its safety stage when the config's guard is on) and its real-time method
``step(q, xdot, dt, qdot)``, which at tick ``k`` receives ``ẋ_{k−1}``: it commands with
the estimate built from the velocity it observed during the previous step (through
``scenario.measurement`` when the scenario simulates a noisy, biased or delayed sensor).

A simulated leader keeps to its joints' velocity limits (``scenario.leader_speed_limit``):
a command beyond them — a target out of reach, a pose near a singularity — is scaled
down, its direction kept, and the steps where that happened are counted in
``info["leader_speed_capped"]``.

The controller's per-step record (``diagnostic_names`` and ``last_record``: the safety
stage's conditioning, fault and saturation columns) is written to
:attr:`Trajectory.extra <pinfollow.sim.trajectory.Trajectory.extra>`, and what it keeps of the
run (``run_info()``: the guard's counts) to :attr:`Trajectory.info`.

Nothing computed is lost: when a step raises (a
:class:`~pinfollow.errors.MeasurementError`, an agent's bug, ``KeyboardInterrupt``), the
exception leaves with the rows already recorded as ``exc.partial_trajectory`` (its
``info`` holds ``status: "failed"``, ``stopped_at_step``, ``stopped_at_time`` and
``error``) and ``exc.stopped_at_step``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..errors import PinfollowError
from ..leaders.base import Leader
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

    Raises:
        BaseException: Whatever a step raised, with ``partial_trajectory`` (the rows
            recorded before it) and ``stopped_at_step`` attached.
    """
    model = scenario.robot.model
    part = scenario.partition
    leader, controller = scenario.leader, scenario.controller
    if controller.follower is not scenario.follower:
        raise PinfollowError(
            "scenario.controller does not drive scenario.follower: after replacing the "
            "follower, give it a controller too (pinfollow.control.controller.Controller, or "
            "pinfollow.control.guard.Guard for the safety stage)"
        )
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
    xd_rec = scenario.targets_at(t_rec)

    diag_names = controller.diagnostic_names
    diag_rec = np.full((n_rows, len(diag_names)), np.nan)
    sensor = scenario.measurement
    meas_rec = np.full((n_rows, m), np.nan) if sensor is not None else None

    def record(k_done: int) -> Trajectory:
        """The first ``k_done`` rows as a Trajectory."""
        extra = {name: diag_rec[:k_done, i] for i, name in enumerate(diag_names)}
        if meas_rec is not None:
            axes = scenario.task.axes
            extra.update({f"xdot_meas.{a}": meas_rec[:k_done, i] for i, a in enumerate(axes)})
        info: dict[str, object] = {
            "n_targets": len(scenario.targets),
            "target_duration": scenario.target_duration,
            **controller.run_info(),
        }
        if caps is not None:
            info["leader_speed_capped"] = capped
        return Trajectory(
            t=t_rec[:k_done],
            q=q_rec[:k_done],
            qdot=qdot_rec[:k_done],
            x=pos_rec[:k_done, rows],
            xdot=vel_rec[:k_done, rows],
            v_F=vF_rec[:k_done],
            x_d=xd_rec[:k_done],
            q_names=coordinate_names(model, "q", tangent=False),
            qdot_names=coordinate_names(model, "qdot", tangent=True),
            axes=list(scenario.task.axes),
            extra=extra,
            info=info,
        )

    leader.reset()
    controller.reset()
    if sensor is not None:
        sensor.reset()
    q = np.array(scenario.q0, dtype=float)
    lead, foll = part.leader_idx, part.follower_idx
    lead_shape = (part.n_leader,)
    informed = controller.knows_target
    xdot_prev: np.ndarray | None = None
    speed_cap = scenario.leader_speed_limit
    caps = None if speed_cap is None else [float(c) for c in speed_cap]
    capped = 0
    k = 0
    try:
        for k in range(n_rows):
            qdot = qdot_rec[k]  # filled in place: the leader's, then the follower's coordinates
            x_d = xd_rec[k]
            J6 = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
            pos_rec[k] = data.oMf[frame_id].translation
            u_L, was_capped = leader_command(leader, q, x_d, t_rec[k], lead_shape, caps)
            capped += was_capped
            qdot[lead] = u_L
            if informed:
                controller.set_target(x_d)
            observed = xdot_prev
            if sensor is not None and meas_rec is not None and k > 0:
                observed = sensor.observe(xdot_prev)
                meas_rec[k] = np.nan if observed is None else observed
            qdot[foll] = controller.step(q, observed, dt, qdot)
            vF_rec[k] = controller.v_F  # the estimate used over this step (after its update)
            if diag_names:
                diag_rec[k] = controller.last_record
            np.dot(J6[:3], qdot, out=vel_rec[k])  # qdot is zero on joints that do not move
            q_rec[k] = q
            if on_step is not None:
                on_step(k, float(t_rec[k]), q_rec[k])
            if k < n:
                q = pin.integrate(model, q, qdot * dt)
                xdot_prev = vel_rec[k, rows]
    except BaseException as exc:
        partial = record(k)
        partial.info.update(
            status="failed",
            stopped_at_step=k,
            stopped_at_time=float(t_rec[k]) if n_rows else 0.0,
            error=f"{type(exc).__name__}: {exc}",
        )
        exc.partial_trajectory = partial  # type: ignore[attr-defined]
        exc.stopped_at_step = k  # type: ignore[attr-defined]
        raise

    return record(n_rows)


def leader_command(
    leader: Leader,
    q: np.ndarray,
    x_d: np.ndarray,
    t: float,
    shape: tuple[int],
    caps: list[float] | None,
) -> tuple[np.ndarray, bool]:
    """The leader's command of one step, checked and kept to its speed caps.

    Args:
        leader: The leader.
        q: The configuration (nq,).
        x_d: The target (m,) [m].
        t: The time [s].
        shape: ``(l,)``, the leader's tangent size.
        caps: The velocity limit of each leader coordinate, or ``None``
            (:attr:`pinfollow.Scenario.leader_speed_limit`).

    Returns:
        The command (l,), and whether the caps scaled it down.

    Raises:
        PinfollowError: The leader did not return l real numbers.
    """
    u = leader.command(q, x_d, t)
    if not (type(u) is np.ndarray and u.shape == shape):
        u = _leader_command(leader, u, shape)
    if caps is not None:
        scale = _speed_scale(u, caps)
        if scale < 1.0:
            return u * scale, True
    return u, False


def _leader_command(leader: object, u: object, shape: tuple[int]) -> np.ndarray:
    """A leader's command as a float array of l numbers.

    Raises:
        PinfollowError: It is not l real numbers.
    """
    try:
        arr = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != shape:
        got = f"shape {arr.shape}" if arr is not None else type(u).__name__
        raise PinfollowError(
            f"{type(leader).__name__}.command returned {got}; expected the {shape[0]} "
            "leader velocities"
        )
    return arr


def _speed_scale(u: np.ndarray, caps: list[float]) -> float:
    """The factor (≤ 1) that brings every coordinate of ``u`` within its cap.

    A simulated person cannot move a joint faster than its velocity limit: a command
    beyond it (a far target, a singular pose) is shrunk by one factor, its direction kept.
    """
    scale = 1.0
    for value, cap in zip(u.tolist(), caps, strict=True):
        if value > cap or -value > cap:
            scale = min(scale, cap / abs(value))
    return scale
