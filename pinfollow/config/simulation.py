"""``simulation:`` → step, duration, initial configuration and singularity damping.

The simulated velocity sensor (``simulation.measurement``) is read with the safety
settings (:mod:`pinfollow.config.safety`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..law.inverse import DEFAULT_MAX_DAMPING, DEFAULT_SINGULAR_THRESHOLD, Damping
from .model import configuration
from .reader import Reader, located

#: Most steps a simulation may have (its record is kept in memory).
MAX_STEPS = 10_000_000
#: Keys of ``simulation.damping``.
DAMPING_KEYS = ("threshold", "max")


@dataclass
class Simulation:
    """The validated ``simulation:`` section (without the measurement model).

    Attributes:
        dt: Time step [s].
        duration: Length of the run [s].
        q0: Initial configuration (nq).
        initial: The configured initial values by joint name (a recorded leader adds
            its joints' starting values).
        damping: Damped least squares near singularities of the inverses.
    """

    dt: float
    duration: float
    q0: np.ndarray
    initial: dict[str, Any]
    damping: Damping

    def set_initial(self, model: Any, values: dict[str, float]) -> None:
        """Set one-coordinate joints of q0 (and of ``initial``) by name."""
        for name, value in values.items():
            self.q0[model.joints[model.getJointId(name)].idx_q] = value
            self.initial[name] = value

    def resolved(self) -> dict[str, Any]:
        """The section as plain values (``initial`` is shared, not copied)."""
        return {
            "dt": self.dt,
            "duration": self.duration,
            "initial": self.initial,
            "damping": {"threshold": self.damping.threshold, "max": self.damping.max_damping},
        }


def build_simulation(r: Reader, model: Any, default_duration: float) -> Simulation:
    """Read ``simulation:``.

    Args:
        r: The config's reader.
        model: The Pinocchio model (for ``simulation.initial``).
        default_duration: The duration when none is given [s] (number of targets ×
            ``task.target_duration``).

    Raises:
        ConfigError: A non-positive step, a duration shorter than one step or of more
            than MAX_STEPS steps, an unknown initial joint or damping key.
    """
    sim = r.section("simulation")
    dt = r.number("simulation.dt", r.get("simulation", "dt"), positive=True)
    duration = r.number(
        "simulation.duration",
        r.get("simulation", "duration", default_duration, cfg=sim),
        positive=True,
    )
    if duration < dt:
        raise r.error(
            "simulation.duration", f"expected at least one step of dt = {dt}, got {duration}"
        )
    if duration / dt > MAX_STEPS:
        raise r.error(
            "simulation.dt",
            f"expected at most {MAX_STEPS:.0e} steps; duration / dt = {duration / dt:.3g}",
        )
    with located(r, "simulation.initial"):
        initial = r.joint_numbers("simulation.initial", sim.get("initial") or {})
        q0 = configuration(r, "simulation.initial", model, initial)
    damping = _damping(r, sim.get("damping") or {})
    return Simulation(dt, duration, q0, initial, damping)


def _damping(r: Reader, value: Any) -> Damping:
    """``simulation.damping``: ``threshold`` and ``max`` of the damped inverse."""
    d = r.mapping("simulation.damping", value)
    r.known_keys("simulation.damping", d, DAMPING_KEYS)
    return Damping(
        threshold=r.number(
            "simulation.damping.threshold",
            r.get("simulation.damping", "threshold", DEFAULT_SINGULAR_THRESHOLD, cfg=d),
            minimum=0.0,
        ),
        max_damping=r.number(
            "simulation.damping.max",
            r.get("simulation.damping", "max", DEFAULT_MAX_DAMPING, cfg=d),
            minimum=0.0,
        ),
    )
