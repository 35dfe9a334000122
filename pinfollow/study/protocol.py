"""The session's plan: the blocks a participant runs, in order, and each block's config.

For each condition of the order (:mod:`pinfollow.study.order`): a training block of
``--training`` seconds on targets drawn from the config's own (so the person learns the
condition, not the sequence), then the condition's trial: the config's targets, each for
``task.target_duration`` seconds. Each condition's config is the one
``pinfollow experiment`` runs (:data:`pinfollow.experiment.CONDITIONS`, and the config's
own follower as one more condition, :func:`pinfollow.experiment.own_condition`), so the
follower of a block is built exactly as the experiment builds it. With personalisation
on, the fit runs once HC and PC are done (while the participant rests) and a validation
block follows: targets the person has not reached, the default and the personal follower
alternating from one target to the next.
"""

from __future__ import annotations

import copy
import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, PinfollowError
from .order import ConditionOrder

#: Training targets per condition at most (drawn from the config's).
TRAINING_TARGETS = 4
#: Targets of the validation block (each follower gets half).
VALIDATION_TARGETS = 8


@dataclass
class Block:
    """One block of the session.

    Attributes:
        index: Its number in the session (1, 2, …).
        kind: ``"training"``, ``"trial"`` or ``"validation"``.
        condition: The condition (``"validation"`` for the validation block).
        config: The block's config mapping (for validation: the default follower's).
        targets: The targets (G, m) [m].
        target_duration: Seconds per target [s].
        followers: Validation only: ``"default"`` or ``"personal"`` per target.
    """

    index: int
    kind: str
    condition: str
    config: dict[str, Any]
    targets: np.ndarray
    target_duration: float
    followers: list[str] = field(default_factory=list)

    @property
    def folder_name(self) -> str:
        """The block's folder under the participant's: the condition for a trial."""
        if self.kind == "trial":
            return self.condition
        if self.kind == "validation":
            return "validation"
        return f"training/{self.condition}"

    @property
    def duration(self) -> float:
        """The block's length [s]."""
        return float(len(self.targets) * self.target_duration)


def condition_configs(
    cfg: Mapping[str, Any], base_dir: str, file: str | None, names: Sequence[str] | None
) -> dict[str, dict[str, Any]]:
    """Each condition's config, as ``pinfollow experiment`` builds it.

    Args:
        cfg: The config mapping.
        base_dir: Where its paths resolve.
        file: Its file (for messages).
        names: The conditions to run (default: the experiment's, in its order).

    Raises:
        ConfigError: An unknown condition name.
    """
    from ..batch.experiment import condition_table
    from ..config import apply_overrides
    from ..errors import suggest

    base, table = condition_table(cfg, base_dir, file)
    chosen = list(table) if names is None else list(names)
    for c in chosen:
        if c not in table:
            raise ConfigError(
                f"--conditions: unknown condition {c!r}.{suggest(c, table)} Conditions: "
                f"{', '.join(table)}"
            )
    if len(set(chosen)) != len(chosen):
        raise ConfigError(f"--conditions: a condition is named twice ({', '.join(chosen)})")
    return {c: apply_overrides(base, table[c], file=file) for c in chosen}


def build_all(
    configs: Mapping[str, Mapping[str, Any]], base_dir: str, file: str | None
) -> dict[str, Any]:
    """Build every condition's scenario once, before the session starts.

    Raises:
        ConfigError: One or more conditions cannot be built; the message names each and why.
    """
    from ..config import build_scenario

    built, failed = {}, []
    for c, conf in configs.items():
        try:
            built[c] = build_scenario(copy.deepcopy(dict(conf)), base_dir=base_dir)
        except PinfollowError as exc:
            failed.append(f"{c}: {exc}")
    if failed:
        raise ConfigError(
            f"{len(failed)} of the {len(configs)} conditions cannot be built, so the session "
            "does not start (nothing was recorded): "
            + "; ".join(failed)
            + ". Fix the config, or leave those conditions out with --conditions"
        )
    return built


def training_targets(targets: np.ndarray, participant: str, condition: str, n: int) -> np.ndarray:
    """``n`` of the config's targets, drawn for this participant and condition (seeded)."""
    seed = int.from_bytes(hashlib.sha256(f"{participant}/{condition}".encode()).digest()[:8], "big")
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(targets), size=min(n, len(targets)), replace=False)
    return np.asarray(targets, dtype=float)[pick]


def plan_blocks(
    order: ConditionOrder,
    configs: Mapping[str, dict[str, Any]],
    participant: str,
    training: float,
) -> list[Block]:
    """The training and trial blocks of every condition, in the running order.

    Args:
        order: The conditions' order.
        configs: Each condition's config.
        participant: The participant ID (seeds the training targets).
        training: Seconds of training per condition (0: none).
    """
    blocks: list[Block] = []
    for c in order.conditions:
        conf = configs[c]
        targets = np.asarray(conf["task"]["targets"], dtype=float).reshape(
            len(conf["task"]["targets"]), -1
        )
        hold = float(conf["task"]["target_duration"])
        if training > 0:
            n = max(1, min(TRAINING_TARGETS, int(round(training / hold))))
            per = training / n
            picked = training_targets(targets, participant, c, n)
            blocks.append(Block(len(blocks) + 1, "training", c, conf, picked, per))
        blocks.append(Block(len(blocks) + 1, "trial", c, conf, targets, hold))
    return blocks


def alternation(participant: str, n: int) -> list[str]:
    """Which follower reaches each validation target: alternating, the first chosen from the ID."""
    first = hashlib.sha256(f"{participant}/validation".encode()).digest()[0] % 2
    names = ("default", "personal")
    return [names[(i + first) % 2] for i in range(n)]
