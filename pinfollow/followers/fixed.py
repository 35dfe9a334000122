"""FE: the follower joints do not move."""

from __future__ import annotations

import numpy as np

from .base import Follower


class FixedFollower(Follower):
    """Follower joints do not move."""

    type_name = "fixed"
    condition = "FE"

    def step(self, q, xdot, dt, qdot=None):  # noqa: D102 (documented in Follower)
        self.check_measurement(q, xdot, dt)
        return np.zeros(self.partition.n_follower)

    def linear_map(self) -> np.ndarray:
        """``S`` with ``q̇_F = S q̇_L``: zero (what an aware leader plans with)."""
        return np.zeros((self.partition.n_follower, self.partition.n_leader))
