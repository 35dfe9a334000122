"""A user's follower for the cluster tests: q̇_elbow = c · q̇_shoulder, able to kill its worker.

``die: once`` sends SIGKILL to the process running it at tick 20 the first time (a marker
file next to ``log`` remembers it), ``die: always`` every time; each kill is a line of
``log`` first. The law itself is in the helper module ``law`` (loaded from the same
folder), so that both files travel to the workers.
"""

import os
import signal
from pathlib import Path

import numpy as np
from law import elbow_speed

import pinfollow as pf

KILL_TICK = 20


class Coupled(pf.Follower):
    """q̇_elbow = c · q̇_shoulder (measured), and a kill switch for worker-failure tests."""

    parameters = (
        pf.Parameter("coupling", "number", "c [1].", default=1.0),
        pf.Parameter(
            "die",
            "choice",
            "never, once or always.",
            default="never",
            choices=("never", "once", "always"),
        ),
        pf.Parameter("log", "string", "The file each kill is written to first.", default=""),
    )
    uses_qdot = True

    def __init__(self, model, partition, task, posture, coupling, die, log):
        super().__init__(model, partition, task, posture)
        self.coupling, self.die, self.log = coupling, die, log
        self.ticks = 0

    def reset(self):
        super().reset()
        self.ticks = 0

    def step(self, q, xdot, dt, qdot=None):
        self.ticks += 1
        if self.ticks == KILL_TICK and self.die != "never":
            once = Path(self.log + ".once")
            if self.die == "always" or not once.exists():
                if self.die == "once":
                    once.touch()
                with open(self.log, "a") as fh:
                    fh.write(f"{self.die} {os.getpid()}\n")
                os.kill(os.getpid(), signal.SIGKILL)
        shoulder = 0.0 if qdot is None else qdot[self.partition.leader_idx[-1]]
        return np.full(self.partition.n_follower, elbow_speed(self.coupling, shoulder))
