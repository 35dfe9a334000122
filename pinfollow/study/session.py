"""A participant's session: the blocks in order, their folders, session.json, resume.

Outputs under ``DIR/ID/``:

* ``session.json``: the order (and the Latin square's row), when each block started, its
  rows, held and occluded rows, input samples received, used and dropped, latencies
  (input sample → command, command → drawn frame) and the page's frame rate; with
  personalisation, the fit and whether the personal follower helped;
* one run folder per trial, ``DIR/ID/<condition>/`` (``trajectory.csv``,
  ``metrics.json``, ``config.yaml``: what ``view``, ``fit`` and ``experiment --from``
  read), the training blocks under ``DIR/ID/training/<condition>/``, the validation
  block under ``DIR/ID/validation/``, and each block's raw input beside its trajectory:
  ``input.csv`` (joint angles as received), or the markers as ``markers.c3d`` and
  ``markers.csv`` (:mod:`pinfollow.study.markers`).

session.json is rewritten (whole) after every block, so a session stopped by Ctrl-C, a
crash or the operator keeps every finished block; ``--resume`` reads it and starts at the
first block not finished, in the order it recorded.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..bridge.timing import real_time_process
from ..errors import ConfigError, PinfollowError
from ..sim import outputs
from .engine import BlockOutcome, Loop, Operator, SessionAborted
from .inputs import DEFAULT_INPUT_TIMEOUT, PersonInput
from .order import ConditionOrder, condition_order
from .protocol import (
    VALIDATION_TARGETS,
    Block,
    alternation,
    build_all,
    condition_configs,
    plan_blocks,
)

#: A participant ID names a folder: these characters only.
ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
#: The files of a block's run folder.
BLOCK_FILES = (
    outputs.TRAJECTORY,
    outputs.METRICS,
    outputs.CONFIG,
    "input.csv",
    "markers.csv",
    "markers.c3d",
)
#: Seconds the fit may take before the validation block goes on without it [s].
FIT_TIMEOUT = 600.0
LOCK_NAME = ".study.lock"


def check_participant(participant: str) -> str:
    """The participant ID, checked: it names the session's folder.

    Raises:
        ConfigError: Empty, too long, or with characters a folder name must not have.
    """
    if not ID_PATTERN.fullmatch(participant or "") or participant in (".", ".."):
        bad = sorted({c for c in participant if not (c.isalnum() or c in "_.-")})
        shown = f" (it contains {' '.join(repr(c) for c in bad)})" if bad else ""
        raise ConfigError(
            f"--participant {participant!r}: an ID names the session's folder, so it takes "
            f"letters, digits, '-', '_' and '.', starts with a letter or digit and has at "
            f"most 64 characters{shown}; e.g. P07"
        )
    return participant


@dataclass
class StudyOptions:
    """What ``pinfollow study`` was asked (see its ``--help``)."""

    participant: str
    conditions: Sequence[str] | None = None
    order: str = "latin"
    training: float = 30.0
    rest: float = 30.0
    display: tuple[str, int] = ("127.0.0.1", 8765)
    lsl_name: str | None = "pinfollow"
    resume: bool = False
    out: Path = Path("study")
    unattended: bool = False
    personalise: bool = True
    input_timeout: float = DEFAULT_INPUT_TIMEOUT
    open_browser: bool = False
    fit_args: Sequence[str] = ()
    speed: float = 1.0


class SessionLock:
    """``DIR/ID/.study.lock``: one study of a participant at a time.

    Raises:
        PinfollowError: Another live process holds the lock.
    """

    def __init__(self, folder: Path):
        from ..files.pids import pid_alive

        self.path = folder / LOCK_NAME
        folder.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(self.path.read_text().split()[0])
                except (OSError, ValueError, IndexError):
                    pid = -1
                if pid_alive(pid) and pid != os.getpid():
                    raise PinfollowError(
                        f"{folder}: another study of this participant is running (process "
                        f"{pid}); two studies at once need two participant IDs or two --out "
                        "folders"
                    ) from None
                self.path.unlink(missing_ok=True)  # left by a process that has ended
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(f"{os.getpid()}\n")
            return
        raise PinfollowError(f"{self.path}: cannot take the session's lock")

    def release(self) -> None:
        """Remove the lock."""
        self.path.unlink(missing_ok=True)


def _iso(t: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(t)) + f".{int((t % 1) * 1000):03d}"


class Study:
    """One participant's session (built, checked, then run with :meth:`run`).

    Args:
        config: The YAML config (a file or a bundled config's name).
        person: The input (``--input``).
        options: The rest of the command line.
        overrides: ``--set`` overrides.

    Raises:
        ConfigError: A bad ID, condition, or a condition that cannot be built.
        PinfollowError: The session's folder is locked, the port is in use, …
    """

    def __init__(
        self,
        config: str | os.PathLike[str],
        person: PersonInput,
        options: StudyOptions,
        overrides: Mapping[str, Any] | None = None,
    ):
        from ..config import apply_overrides, read_yaml
        from ..models.bundled import resolve_config

        self.options = options
        self.participant = check_participant(options.participant)
        self.config_path = resolve_config(config)
        file = str(self.config_path)
        cfg = apply_overrides(read_yaml(self.config_path), overrides, file=file)
        self.base_dir = str(self.config_path.resolve().parent)
        self.cfg = cfg
        self.configs = condition_configs(cfg, self.base_dir, file, options.conditions)
        self.scenarios = build_all(self.configs, self.base_dir, file)
        first = next(iter(self.scenarios.values()))
        self.dt = float(first.dt)
        self.person = person
        self.folder = Path(options.out) / self.participant
        self.session_file = self.folder / "session.json"
        self.record = self._start_record()
        order = ConditionOrder(**self.record["order_state"]) if options.resume else (
            condition_order(list(self.configs), self.participant, options.order)
        )  # fmt: skip
        self.order = order
        self.blocks = plan_blocks(order, self.configs, self.participant, options.training)
        if options.speed != 1.0 and not person.simulated:
            raise ConfigError(
                f"--speed {options.speed:g}: only a simulated participant (--input sim) runs "
                "faster than real time"
            )
        #: Times the operator had each block (by index) started again.
        self.repeats: dict[int, int] = {}
        self.personalise = options.personalise and "HC" in self.configs and "PC" in self.configs

    # -- session.json ---------------------------------------------------------------------

    def _start_record(self) -> dict[str, Any]:
        if self.options.resume:
            if not self.session_file.is_file():
                raise PinfollowError(
                    f"--resume: {self.session_file} does not exist (no session of "
                    f"{self.participant!r} to resume under {self.options.out})"
                )
            try:
                record = json.loads(self.session_file.read_text())
            except (OSError, ValueError) as exc:
                raise PinfollowError(f"--resume: {self.session_file}: unreadable ({exc})") from None
            if record.get("config") != str(self.config_path.resolve()):
                raise PinfollowError(
                    f"--resume: the session was recorded with {record.get('config')}, not "
                    f"{self.config_path.resolve()}"
                )
            want = record["order"]["conditions"]
            if sorted(want) != sorted(self.configs):
                raise PinfollowError(
                    f"--resume: the session runs the conditions {', '.join(want)}; "
                    f"--conditions gives {', '.join(self.configs)}"
                )
            o = record["order"]
            record["order_state"] = {
                "conditions": tuple(o["conditions"]), "method": o["method"], "row": o["latin_row"],
                "rows": o["latin_rows"], "chosen_by": o["chosen_by"],
            }  # fmt: skip
            record["resumed"] = record.get("resumed", 0) + 1
            return record
        if self.session_file.exists():
            raise PinfollowError(
                f"{self.session_file} exists: participant {self.participant!r} already has a "
                "session there; --resume continues it, another --out or ID starts a new one"
            )
        return {"blocks": []}

    def _write_record(self, status: str) -> None:
        from ..files.atomic import write_json

        self.record["status"] = status
        rec = {k: v for k, v in self.record.items() if k != "order_state"}
        rec["updated"] = _iso(time.time())
        write_json(self.session_file, rec)

    def _done(self, block: Block) -> bool:
        return any(
            b["index"] == block.index and b["status"] == "done" for b in self.record["blocks"]
        )

    # -- the run --------------------------------------------------------------------------

    def run(self) -> dict[str, Any]:
        """Run the session; returns session.json's content.

        Raises:
            KeyboardInterrupt: Ctrl-C (session.json says ``interrupted``; what is done is kept).
        """
        from .display import Display
        from .scene import ChainView

        lock = SessionLock(self.folder)
        display = None
        outlet = None
        try:
            operator = Operator()
            sc = next(iter(self.scenarios.values()))
            view = ChainView(sc.robot.model, sc.task.frame_id, sc.task.axis_index)
            all_targets = np.vstack([np.asarray(b.targets) for b in self.blocks])
            display = Display(*self.options.display, on_command=operator.command)
            display.set_scene(view.scene(np.asarray(sc.q0), all_targets, sc.task.axis_index))
            push = None
            if self.options.lsl_name:
                from ..sim.trajectory import coordinate_names
                from .state_outlet import StateOutlet

                outlet = StateOutlet(
                    self.options.lsl_name, list(sc.task.axes),
                    coordinate_names(sc.robot.model, "q", tangent=False),
                    [*self.order.conditions, "validation"], 1.0 / self.dt, self.participant,
                )  # fmt: skip
                push = outlet.push
            loop = Loop(
                view, self.options.speed / self.dt, self.person, display.publish_state,
                display.publish_status, push, operator, self.participant, self.options.input_timeout,
                self.options.unattended,
            )  # fmt: skip
            display.on_report = loop.on_report
            warm_up(self.scenarios.values())
            # the loop takes the GIL back from the page's and the input's threads within
            # 0.1 ms, and its sleeps end within a microsecond of their time
            real_time_process()
            loop.page_connected = lambda: display.pages_connected > 0
            self.record.update(
                participant=self.participant, config=str(self.config_path.resolve()),
                input=self.person.name, rate_hz=1.0 / self.dt, order=self.order.to_json(),
                display=display.url, operator=display.operator_url,
                lsl_stream=None if outlet is None else outlet.name,
            )  # fmt: skip
            self.record.setdefault("created", _iso(time.time()))
            self._write_record("running")
            self._say(
                f"study: participant {self.participant}, order {', '.join(self.order.conditions)}"
                + (f" (Latin square row {self.order.row})" if self.order.row is not None else "")
                + f"; participant's page {display.url}, operator's page {display.operator_url}"
                + ("" if outlet is None else f"; LSL stream {outlet.name}")
            )
            if self.options.open_browser:
                import webbrowser

                webbrowser.open(display.operator_url)
                webbrowser.open(display.url)
            status = self._run_blocks(loop)
            self._write_record(status)
            return self.record
        except KeyboardInterrupt:
            self._write_record("interrupted")
            raise
        except SessionAborted:
            self._write_record("aborted")
            return self.record
        finally:
            if display is not None:
                display.close()
            if outlet is not None:
                outlet.close()
            self.person.close()
            lock.release()

    def _say(self, text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    def _run_blocks(self, loop: Loop) -> str:
        todo = [b for b in self.blocks if not self._done(b)]
        if not todo and not self._validation_due():
            return "done"
        loop.wait_for_start("the session starts when the operator presses Start")
        first = True
        for block in todo:
            if not first:
                loop.rest(self.options.rest, f"next: block {block.index} of {len(self.blocks)}")
            first = False
            while True:
                outcome = self._run_one(loop, block)
                if outcome.status != "repeat":
                    break
                self.repeats[block.index] = self.repeats.get(block.index, 0) + 1
                loop.rest(min(self.options.rest, 10.0), "the block starts again")
            if outcome.status == "aborted":
                raise SessionAborted("aborted by the operator")
        if self._validation_due():
            self._personalise(loop)
        return "done"

    def _block_scenario(self, conf: Mapping[str, Any], block: Block) -> Any:
        from ..config import apply_overrides, build_scenario

        over = {
            "task.targets": np.asarray(block.targets).tolist(),
            "task.target_duration": float(block.target_duration),
            "simulation.duration": None,
        }
        return build_scenario(apply_overrides(dict(conf), over), base_dir=self.base_dir)

    def _run_one(
        self, loop: Loop, block: Block, scenarios: dict[str, Any] | None = None
    ) -> BlockOutcome:
        if scenarios is None:
            scenarios = {"default": self._block_scenario(block.config, block)}
        code = block.condition
        of = f" of {len(self.blocks)}" if block.index <= len(self.blocks) else " (after the plan)"
        self._say(f"block {block.index}{of}: {block.kind} {block.condition}")
        try:
            outcome = loop.run_block(block, scenarios, len(self.blocks), code)
        except BaseException as exc:
            # Ctrl-C, SIGTERM or a fault mid-block: the rows recorded are kept, marked
            # incomplete; --resume runs the block again from its start
            partial = getattr(exc, "block_outcome", None)
            self._save_block(block, scenarios, partial, failed=f"{type(exc).__name__}: {exc}")
            raise
        if outcome.status == "repeat":
            return outcome
        self._save_block(block, scenarios, outcome)
        return outcome

    def _save_block(
        self,
        block: Block,
        scenarios: Mapping[str, Any],
        outcome: BlockOutcome | None,
        failed: str | None = None,
    ) -> None:
        """The block's run folder and its entry of session.json."""
        from ..config import dump_config
        from ..files.atomic import write_json, write_text
        from ..files.runfolder import RunFolder

        entry: dict[str, Any] = {
            "index": block.index, "kind": block.kind, "condition": block.condition,
            "folder": block.folder_name, "targets": len(block.targets),
            "target_duration_s": block.target_duration,
            "repeats": self.repeats.get(block.index, 0),
        }  # fmt: skip
        self.record["blocks"] = [b for b in self.record["blocks"] if b["index"] != block.index]
        if outcome is None or outcome.trajectory is None:
            entry.update(status="interrupted" if failed else "aborted", error=failed)
            if outcome is not None:
                entry.update(started=_iso(outcome.started), **outcome.timing())
            self.record["blocks"].append(entry)
            self._write_record("running")
            return
        traj = outcome.trajectory
        raw_markers: dict[str, Any] | None = None
        folder = RunFolder(self.folder / block.folder_name, key="--out", replaces=BLOCK_FILES)
        try:
            with folder:
                sc = scenarios["default"]
                write_text(folder.file(outputs.CONFIG), dump_config(sc.config))
                traj.write_csv(folder.file(outputs.TRAJECTORY))
                metrics: dict[str, Any] = traj.metrics() if len(traj) >= 2 else {}
                if outcome.status != "done":
                    metrics["status"] = "failed"
                    metrics["error"] = failed or outcome.status
                write_json(folder.file(outputs.METRICS), metrics)
                names, times, values = self.person.raw()
                if names:
                    _write_raw(folder.file("input.csv"), names, times, values)
                markers = self.person.raw_markers()
                if markers is not None:
                    from .markers import write_markers

                    write_markers(
                        folder.file("markers.csv"),
                        folder.file("markers.c3d"),
                        markers,
                        getattr(self.person, "rate", None),
                    )
                    rate = getattr(self.person, "rate", None) or markers.rate
                    raw_markers = {"frames": len(markers), "rate_hz": rate,
                                   "markers": list(markers.labels)}  # fmt: skip
                if outcome.status != "done":
                    raise _Incomplete(outcome.status)
        except _Incomplete:
            pass
        entry.update(
            status=outcome.status if failed is None else "interrupted", error=failed,
            started=_iso(outcome.started), rows=len(traj),
            duration_s=float(traj.t[-1]) if len(traj) else 0.0,
            metrics={k: v for k, v in (traj.metrics() if len(traj) >= 2 else {}).items()},
            **outcome.timing(),
        )  # fmt: skip
        if raw_markers is not None:
            entry["raw_markers"] = raw_markers
        if block.kind == "validation":
            entry["segments"] = [
                {"first_row": a, "last_row": b, "follower": who} for a, b, who in outcome.segments
            ]
        self.record["blocks"].append(entry)
        self.record["blocks"].sort(key=lambda b: b["index"])
        self._write_record("running")

    # -- personalisation ------------------------------------------------------------------

    def _validation_due(self) -> bool:
        if not self.personalise:
            return False
        done = {
            b["condition"]
            for b in self.record["blocks"]
            if b["kind"] == "trial" and b["status"] == "done"
        }
        finished = self.record.get("personalisation", {}).get("validation") is not None
        return {"HC", "PC"} <= done and not finished

    def _personalise(self, loop: Loop) -> None:
        """The fit while the participant rests, then the validation block."""
        from ..config import apply_overrides

        fit_dir = self.folder / "fit"
        cmd = [
            sys.executable, "-m", "pinfollow", "fit", str(self.config_path),
            str(self.folder / "HC"), str(self.folder / "PC"), "--out", str(fit_dir),
            "--no-progress", *self.options.fit_args,
        ]  # fmt: skip
        log = self.folder / "fit.log"
        started = time.time()
        self._say(f"fit: {' '.join(cmd[3:])} (log {log})")
        with open(log, "wb") as fh:
            proc = subprocess.Popen(
                cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
            )
        try:
            loop.rest(
                self.options.rest,
                "the next block starts soon",
                ready=lambda: proc.poll() is not None,
            )
        except BaseException:
            proc.terminate()
            proc.wait(timeout=10)
            raise
        seconds = time.time() - started
        entry: dict[str, Any] = {
            "fit_seconds": round(seconds, 3),
            "fit_folder": "fit",
            "fit_exit": proc.returncode,
        }
        self.record["personalisation"] = entry
        if proc.returncode != 0:
            tail = log.read_text(errors="replace").strip().splitlines()[-3:]
            entry.update(helped=None, reason="the fit failed: " + " | ".join(tail))
            self._write_record("running")
            return
        report = json.loads((fit_dir / "report.json").read_text())
        tuned = report.get("follower") or {}
        objective = report.get("objective", {})
        keys = str(objective.get("metric") or "").split("+")
        if not keys[0]:
            keys = [f"mean_abs_q.{next(iter(self.scenarios.values())).partition.leader_names[0]}"]
        pc = self.configs["PC"]
        personal_conf = apply_overrides(copy.deepcopy(pc), tuned)
        recorded = np.vstack(
            [np.asarray(self.configs[c]["task"]["targets"], dtype=float) for c in ("HC", "PC")]
        )
        from ..fit.tune import held_out_targets

        seed = int.from_bytes(self.participant.encode()[:4].ljust(4, b"\0"), "big")
        targets = held_out_targets(recorded, VALIDATION_TARGETS, seed)
        followers = alternation(self.participant, len(targets))
        hold = float(pc["task"]["target_duration"])
        block = Block(
            len(self.blocks) + 1, "validation", "validation", pc, targets, hold, followers
        )
        scenarios = {
            "default": self._block_scenario(pc, block),
            "personal": self._block_scenario(personal_conf, block),
        }
        accepted = bool(objective.get("accepted", True))
        entry.update(tuned=tuned, accepted_by_fit=accepted, order=followers, objective=keys)
        if not accepted:
            # the personal follower would be the default one: nothing for the person to compare
            entry.update(
                validation=None, helped=False, order=[],
                reason="the fit kept the default follower: "
                + str(objective.get("reason") or "no candidate beat it on held-out targets"),
                fit_objective={k: objective.get(k) for k in ("metric", "default", "personal")},
            )  # fmt: skip
            self._write_record("running")
            return
        self._write_record("running")
        loop.rest(0.0, "")
        outcome = self._run_one(loop, block, scenarios)
        if outcome.status != "done" or outcome.trajectory is None:
            entry.update(validation=None, helped=None, reason=f"validation block {outcome.status}")
            self._write_record("running")
            if outcome.status == "aborted":
                raise SessionAborted("aborted by the operator")
            return
        entry["validation"] = compare_followers(outcome, keys, hold)
        entry["helped"] = entry["validation"]["helped"]
        self._write_record("running")


def warm_up(scenarios: Any) -> None:
    """Run each condition's follower (and simulated participant) for two ticks, then reset.

    The compiled kernels load on a follower's first tick: done here, before the session,
    the first tick of a block is as fast as the others.
    """
    for sc in scenarios:
        q = np.array(sc.q0, dtype=float)
        c = sc.controller
        c.reset()
        c.step(q, None, sc.dt, np.zeros(sc.robot.model.nv))
        c.step(q, np.zeros(sc.task.dim), sc.dt, np.zeros(sc.robot.model.nv))
        c.reset()
        try:
            sc.leader.command(q, sc.targets[0], 0.0)
        except Exception:  # noqa: BLE001 (a leader that needs more than a state: warmed in the block)
            pass
        sc.leader.reset()


class _Incomplete(Exception):
    """A block stopped before its end: its folder is kept, marked incomplete."""


def _write_raw(path: Path, names: Sequence[str], times: np.ndarray, values: np.ndarray) -> None:
    from ..files.atomic import atomic_open

    with atomic_open(path) as fh:
        fh.write(",".join(["t", *names]) + "\n")
        for t, row in zip(times, values, strict=True):
            fh.write(",".join([repr(float(t)), *(repr(float(v)) for v in row)]) + "\n")


def compare_followers(
    outcome: BlockOutcome, objective: Sequence[str], hold: float
) -> dict[str, Any]:
    """The validation block's verdict: the paper's metrics of each follower on its targets.

    Each target's reach is one segment; its metrics are the paper's (time to reach per
    target, the others per second); each follower's value is the mean over its segments.
    The personal follower *helped* when its objective (default: hip utilisation) is lower
    than the default's by more than twice the difference's standard error over the
    targets (the two followers reach different targets; Welch's), and its distance error
    and time to reach exceed the default's by at most the fit's margin (10 %).
    """
    from ..fit.objective import DEFAULT_MARGIN, objective_value, violations
    from ..sim.metrics import compute_metrics

    traj = outcome.trajectory
    assert traj is not None
    by: dict[str, list[dict[str, float]]] = {"default": [], "personal": []}
    for first, last, who in outcome.segments:
        if last - first < 2:
            continue
        seg = _cut(traj, first, last + 1)
        by[who].append(compute_metrics(seg, n_targets=1))
    means = {
        who: {k: float(np.mean([m[k] for m in ms])) for k in ms[0]} if ms else {}
        for who, ms in by.items()
    }
    d, p = means["default"], means["personal"]
    if not d or not p:
        return {
            "helped": None,
            "reason": "a follower reached no target",
            "default": d,
            "personal": p,
        }
    over = violations(p, d, DEFAULT_MARGIN)
    h0, h = objective_value(d, objective), objective_value(p, objective)
    # the two followers reach different targets: a change counts when it exceeds twice
    # its standard error over the targets (Welch's, per follower's segments)
    per = {who: [objective_value(m, objective) for m in ms] for who, ms in by.items()}
    se = math.sqrt(sum(float(np.var(v, ddof=1)) / len(v) if len(v) > 1 else math.inf
                       for v in per.values()))  # fmt: skip
    helped = bool(h < h0 - 2.0 * se and not any(v > 0 for v in over.values()))
    return {
        "helped": helped,
        "standard_error": se,
        "objective_per_target": per,
        "objective": list(objective),
        "default": d,
        "personal": p,
        "targets": {who: len(ms) for who, ms in by.items()},
        "objective_change_percent": 100.0 * (h - h0) / h0 if h0 else math.nan,
        "margin": DEFAULT_MARGIN,
        "over_margin": over,
    }


def _cut(traj: Any, a: int, b: int) -> Any:
    from ..sim.trajectory import Trajectory

    return Trajectory(
        t=traj.t[a:b] - traj.t[a], q=traj.q[a:b], qdot=traj.qdot[a:b], x=traj.x[a:b],
        xdot=traj.xdot[a:b], v_F=traj.v_F[a:b], x_d=traj.x_d[a:b], q_names=traj.q_names,
        qdot_names=traj.qdot_names, axes=traj.axes,
        extra={k: v[a:b] for k, v in traj.extra.items()}, info={"n_targets": 1},
    )  # fmt: skip
