"""The session's loop: every block, rest and pause at the config's rate, with absolute deadlines.

At tick ``k`` of a block (``t_k = k·dt``), with the person's newest reading:

1. the chain shown is the person's joints (the leader's; all of them in HC with a live
   input) and the follower's joints where the follower put them;
2. the follower observes the task velocity of the last step,
   ``ẋ_{k−1} = J(q_{k−1}) q̇_{k−1}``, ``q̇_{k−1}`` made of the person's velocity over that
   step (``difference(q_{k−1}, q_k)/dt``; a simulated person's own command) and the
   follower's command — what :func:`pinfollow.simulate` gives the follower;
3. the follower commands (``scenario.controller.step``, behind the config's safety stage);
   its joints move ``q_{k+1} = integrate(q_k, q̇_k·dt)``;
4. the state goes to the participant's page, the operator's page and the LSL outlet.

Ticks keep the deadlines ``t₀ + j·dt`` (a late tick does not push the next). While the
session is paused, the input has stopped or the participant rests, ticks go on (the state
outlet and the pages stay live) but the block's clock stands still and the follower is
held; after a pause the follower starts again from rest (its estimate reset, as serve does
after a link loss).
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..bridge.timing import LatencyHistogram, NoCyclicGC, RateMeter, Ticker
from ..errors import MeasurementError
from ..sim.scenario import Scenario
from ..sim.trajectory import Trajectory, coordinate_names
from .inputs import PersonInput, Reading
from .protocol import Block
from .scene import ChainView

#: A tick is late when it starts more than this fraction of a period after its deadline.
LATE_FRACTION = 0.5
#: The operator's page gets a status every this many seconds [s].
STATUS_EVERY = 0.1
#: Events kept for the operator's page.
EVENTS_SHOWN = 12

ACTIONS = ("start", "pause", "resume", "repeat", "abort")


class SessionAborted(Exception):
    """The operator aborted the session (what is done is kept)."""


@dataclass
class BlockOutcome:
    """What one block recorded.

    Attributes:
        status: ``"done"``, ``"repeat"`` (the operator asked to run it again) or ``"aborted"``.
        trajectory: The rows recorded (all of them when done; those before the stop else).
        started: Wall-clock time of its first tick [s since the epoch].
        ticks: Ticks while it ran, paused and held included.
        late: Ticks that started late.
        held_ticks: Ticks held because the input had stopped.
        paused_ticks: Ticks paused by the operator.
        occluded_rows: Rows whose input had markers not seen (flagged).
        held_rows: Rows whose seen markers did not determine the joints (held at the last pose).
        guard_stops: Ticks the follower's safety stage stopped it (held, then restarted).
        samples_received: Input samples received during the block.
        samples_used: Input samples a tick used.
        stale_rows: Rows that reused the sample of the row before (no new sample in time).
        input_to_command: Latencies from a tick's reading of the sample to its command [µs].
        input_age: Age of the sample a tick used when it read it [µs].
        command_to_frame: Latencies from the command to the page's frame [µs].
        page_fps: Frame rates the page reported [frames/s].
        segments: Validation only: ``(first row, last row, follower)`` per target.
        events: What happened (input stopped, resumed, paused…), with the block time.
    """

    status: str
    trajectory: Trajectory | None
    started: float
    ticks: int = 0
    late: int = 0
    held_ticks: int = 0
    paused_ticks: int = 0
    occluded_rows: int = 0
    held_rows: int = 0
    guard_stops: int = 0
    samples_received: int = 0
    samples_used: int = 0
    stale_rows: int = 0
    input_to_command: LatencyHistogram = field(default_factory=LatencyHistogram)
    input_age: LatencyHistogram = field(default_factory=LatencyHistogram)
    command_to_frame: LatencyHistogram = field(default_factory=LatencyHistogram)
    page_fps: list[float] = field(default_factory=list)
    segments: list[tuple[int, int, str]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    rate: RateMeter = field(default_factory=RateMeter)

    def timing(self) -> dict[str, Any]:
        """The block's entry of session.json (counts, latencies [ms], frame rate)."""

        def ms(h: LatencyHistogram) -> dict[str, float | None]:
            s = h.summary()
            return {k: (None if math.isnan(s[k]) else s[k] / 1000.0) for k in ("p50", "p99", "max")}

        fps = [f for f in self.page_fps if math.isfinite(f)]
        return {
            "ticks": self.ticks,
            "late_ticks": self.late,
            "rate_hz": None if math.isnan(self.rate.rate()) else self.rate.rate(),
            "held_ticks": self.held_ticks,
            "paused_ticks": self.paused_ticks,
            "occluded_rows": self.occluded_rows,
            "pose_held_rows": self.held_rows,
            "guard_stops": self.guard_stops,
            "input_samples": {
                "received": self.samples_received,
                "used": self.samples_used,
                "dropped": max(0, self.samples_received - self.samples_used),
                "stale_rows": self.stale_rows,
            },
            "latency_ms": {
                "input_to_command": ms(self.input_to_command),
                "input_age": ms(self.input_age),
                "command_to_frame": ms(self.command_to_frame),
            },
            "page_fps": {
                "median": float(np.median(fps)) if fps else None,
                "min": float(np.min(fps)) if fps else None,
                "reports": len(fps),
            },
            "events": self.events,
        }


class Operator:
    """The operator's commands, from the page's thread to the loop's (a queue)."""

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[str] = queue.SimpleQueue()

    def command(self, action: str) -> str | None:
        """Queue an action; returns an error text for an unknown one."""
        if action not in ACTIONS:
            return f"unknown action {action!r}; actions: {', '.join(ACTIONS)}"
        self._queue.put(action)
        return None

    def take(self) -> list[str]:
        """The actions queued since the last call."""
        out = []
        while True:
            try:
                out.append(self._queue.get_nowait())
            except queue.Empty:
                return out


class Loop:
    """The session's ticks: blocks, rests and waits, and what each tick publishes.

    Args:
        view: The chain's geometry (the page's points).
        rate_hz: The loop's rate [Hz]: ``1/simulation.dt``, or a multiple of it for a dry
            run faster than real time (``--speed``).
        person: The input.
        publish_state: Sends the participant's page its newest state.
        publish_status: Sends the operator's page its newest status.
        push_lsl: Publishes a tick on the LSL outlet
            (``push_lsl(target, x, q, condition, block, phase, target_index)``), or ``None``.
        operator: The operator's commands.
        participant: The participant ID (for the operator's page).
        input_timeout: Silence of a live input after which the follower is held [s].
        unattended: Start blocks and resume after the input came back without the
            operator (a dry run).
    """

    def __init__(
        self,
        view: ChainView,
        rate_hz: float,
        person: PersonInput,
        publish_state: Callable[[dict[str, Any]], None],
        publish_status: Callable[[dict[str, Any]], None],
        push_lsl: Callable[..., None] | None,
        operator: Operator,
        participant: str,
        input_timeout: float,
        unattended: bool,
    ):
        self.view = view
        self.ticker = Ticker(rate_hz)
        self.ticker.start()
        self.tick = 0
        self.dt = 1.0 / rate_hz  # the period of a tick [s] (the block's step is its config's dt)
        self.person = person
        self.publish_state = publish_state
        self.publish_status = publish_status
        self.push_lsl = push_lsl
        self.operator = operator
        self.participant = participant
        self.input_timeout = input_timeout
        self.unattended = unattended
        self.seq = 0
        self.shown: tuple[list[list[float]], list[float]] | None = None
        self.last_q: np.ndarray | None = None
        self.status: dict[str, Any] = {}
        self.events: list[str] = []
        self.page_lock = threading.Lock()
        self.page_connected: Callable[[], bool] = lambda: False
        self.page_fps = 0.0
        self.current: BlockOutcome | None = None
        self.total_late = 0
        self._next_status = 0.0

    # -- what the page reports ------------------------------------------------------------

    def on_report(self, report: dict[str, Any]) -> None:
        """A report of the participant's page: frame rate and command → frame latencies."""
        fps = report.get("fps")
        lat = report.get("latency_s")
        with self.page_lock:
            if isinstance(fps, (int, float)) and math.isfinite(fps):
                self.page_fps = float(fps)
                if self.current is not None:
                    self.current.page_fps.append(float(fps))
            if isinstance(lat, list) and self.current is not None:
                for v in lat[:1000]:
                    if isinstance(v, (int, float)) and math.isfinite(v):
                        self.current.command_to_frame.add(max(0.0, float(v)) * 1e6)

    # -- ticks ------------------------------------------------------------------------------

    def _wait_tick(self) -> tuple[float, bool]:
        """Wait for the next deadline; returns the time reached and whether it is late."""
        deadline = self.ticker.deadline(self.tick)
        now = self.ticker.wait(deadline)
        self.tick += 1
        late = now - deadline > LATE_FRACTION * self.dt
        if late:
            self.total_late += 1
            behind = int((now - deadline) / self.dt)
            if behind >= 1:  # far behind (a stall): the missed deadlines are skipped
                self.tick += behind
        return now, late

    def _restart_clock(self) -> None:
        """Deadlines from now on (after a set-up that took longer than a tick)."""
        self.ticker.start()
        self.tick = 0

    def note(self, text: str) -> None:
        """An event for the operator's page."""
        self.events.append(f"{time.strftime('%H:%M:%S')} {text}")
        del self.events[:-EVENTS_SHOWN]

    def _publish(self, mode: str, state: dict[str, Any]) -> None:
        self.seq += 1
        state = {"seq": self.seq, "mode": mode, **state}
        self.publish_state(state)

    def _send_status(self, now: float, **status: Any) -> None:
        if now < self._next_status:
            return
        self._next_status = now + STATUS_EVERY
        cur = self.current
        lat = {
            "input_to_command": _ms(cur.input_to_command if cur else None),
            "command_to_frame": _ms(cur.command_to_frame if cur else None),
        }
        with self.page_lock:
            fps = self.page_fps
        reading = self.person.latest()
        silence = (now - reading.received) if reading is not None else math.inf
        stalled = (not self.person.simulated) and silence > self.input_timeout
        self.status = {
            "participant": self.participant,
            "input": self.person.name,
            "input_stalled": stalled,
            "input_silence": silence if math.isfinite(silence) else -1.0,
            "markers": _marker_quality(reading) if self.person.has_markers else None,
            "latency": lat,
            "page_connected": self.page_connected(),
            "page_fps": fps,
            "rate_hz": 1.0 / self.dt,
            "late_ticks": self.total_late,
            "events": self.events,
            **status,
        }
        self.publish_status(self.status)

    def _idle_tick(self, mode: str, now: float, note: str = "", **status: Any) -> list[str]:
        """A tick outside a block's clock: publish, take the operator's actions."""
        extra = {"rest_left": status.pop("rest_left", None), "note": note}
        self._publish(mode, {"t_cmd": time.time(), **extra})
        if self.push_lsl is not None and self.shown is not None and self.last_q is not None:
            hand = np.asarray(self.shown[1])
            phase = "rest" if mode == "rest" else ("paused" if mode == "paused" else "idle")
            self.push_lsl(None, hand, self.last_q, status.get("condition"), 0, phase, 0)
        self._send_status(now, mode=mode, note=note, rest_left=extra["rest_left"], **status)
        return self.operator.take()

    def wait_for_start(self, note: str) -> None:
        """Ticks until the operator presses start (at once when unattended).

        Raises:
            SessionAborted: The operator aborted.
        """
        if self.unattended:
            self._restart_clock()
            return
        self.note("waiting for the operator's start")
        while True:
            now, _ = self._wait_tick()
            actions = self._idle_tick("wait", now, note, block=0, blocks=0, kind="")
            if "abort" in actions:
                raise SessionAborted("aborted before the first block")
            if "start" in actions:
                self.note("started")
                self._restart_clock()
                return

    def rest(
        self, seconds: float, note: str, ready: Callable[[], bool] | None = None, **status: Any
    ) -> None:
        """A rest of ``seconds`` with a countdown (longer while ``ready()`` is false).

        Raises:
            SessionAborted: The operator aborted.
        """
        left = float(seconds)
        paused = False
        while left > 0 or (ready is not None and not ready()):
            now, _ = self._wait_tick()
            actions = self._idle_tick("rest", now, note, rest_left=max(left, 0.0), **status)
            if "abort" in actions:
                raise SessionAborted("aborted during a rest")
            if "pause" in actions:
                paused = True
            if "resume" in actions or "start" in actions:
                paused = False
            if not paused:
                left -= self.dt

    # -- a block ----------------------------------------------------------------------------

    def run_block(
        self,
        block: Block,
        scenarios: dict[str, Scenario],
        blocks_total: int,
        condition_code: str,
    ) -> BlockOutcome:
        """Run one block; returns what it recorded.

        Args:
            block: The block.
            scenarios: The block's scenario by follower: ``{"default": s}``, and for a
                validation block also ``"personal"``.
            blocks_total: Blocks in the session (for the operator's page).
            condition_code: The condition on the LSL outlet (the validation block's
                is ``"validation"``).
        """
        sc = scenarios["default"]
        model = sc.robot.model
        data = model.createData()
        fid, rows = sc.task.frame_id, sc.task.axis_index
        part = sc.partition
        dt = sc.dt
        targets = np.asarray(block.targets, dtype=float)
        hold = float(block.target_duration)
        n = int(round(len(targets) * hold / dt))
        n_rows = n + 1
        live_hc = (not self.person.simulated) and block.condition == "HC"
        person_v = (
            np.concatenate([part.leader_idx, part.follower_idx]) if live_hc else part.leader_idx
        )
        foll_q = _q_indices(model, part.follower_names)
        lead, foll = part.leader_idx, part.follower_idx
        m = sc.task.dim

        t_rec = np.arange(n_rows) * dt
        index_rec = np.minimum((t_rec / hold).astype(int), len(targets) - 1)
        xd_rec = targets[index_rec]
        q_rec = np.empty((n_rows, model.nq))
        qdot_rec = np.zeros((n_rows, model.nv))
        pos_rec = np.empty((n_rows, 3))
        vel_rec = np.empty((n_rows, 3))
        vF_rec = np.empty((n_rows, m))
        occl_rec = np.zeros(n_rows)
        held_rec = np.zeros(n_rows)
        stale_rec = np.zeros(n_rows)
        ctrl0 = sc.controller
        diag_names = ctrl0.diagnostic_names
        diag_rec = np.full((n_rows, len(diag_names)), np.nan)

        followers = block.followers or ["default"] * len(targets)
        out = BlockOutcome("done", None, time.time())
        self.current = out
        for s in scenarios.values():
            s.leader.reset()
            s.controller.reset()
        q_start = np.array(sc.q0, dtype=float)
        q_follow = q_start[foll_q].copy()
        q_prev: np.ndarray | None = None
        J_prev: np.ndarray | None = None
        qdot_prev: np.ndarray | None = None
        last_person: np.ndarray | None = None
        last_count = 0
        first_count: int | None = None
        page_was = self.page_connected()
        occluded: tuple[str, ...] = ()
        occluded_was: tuple[str, ...] = ()
        ended_told = False
        reset_next = False
        mode = "block"
        held_since = 0.0
        k = 0
        segment_start, segment_follower = 0, followers[0]
        status = {
            "condition": block.condition, "block": block.index, "blocks": blocks_total,
            "kind": block.kind, "targets": len(targets), "duration": block.duration,
        }  # fmt: skip
        self.note(f"block {block.index} ({block.kind} {block.condition}) started")
        phase = {"training": "training", "trial": "trial", "validation": "validation"}[block.kind]
        ctrl = scenarios[followers[0]].controller

        def trajectory(k_done: int) -> Trajectory:
            extra = {name: diag_rec[:k_done, i] for i, name in enumerate(diag_names)}
            extra["input.occluded"] = occl_rec[:k_done]
            extra["input.held"] = held_rec[:k_done]
            extra["input.stale"] = stale_rec[:k_done]
            if block.kind == "validation":
                extra["validation.personal"] = np.array(
                    [followers[i] == "personal" for i in index_rec[:k_done]], dtype=float
                )
            return Trajectory(
                t=t_rec[:k_done], q=q_rec[:k_done], qdot=qdot_rec[:k_done],
                x=pos_rec[:k_done, rows], xdot=vel_rec[:k_done, rows], v_F=vF_rec[:k_done],
                x_d=xd_rec[:k_done],
                q_names=coordinate_names(model, "q", tangent=False),
                qdot_names=coordinate_names(model, "qdot", tangent=True),
                axes=list(sc.task.axes), extra=extra,
                info={"n_targets": len(targets), "target_duration": hold, **ctrl.run_info()},
            )  # fmt: skip

        # a collection's pause is the length of a tick (or several): it comes first, then the
        # block's clock and the input's start (a replayed file's clock starts there; started
        # before the collection, it ran ahead of the rows by the collection's length, and
        # the block's first ticks were late)
        quiet = NoCyclicGC().__enter__()
        try:
            self._restart_clock()
            self.person.begin_block(sc, q_start)
        except BaseException:
            quiet.__exit__()  # an input that cannot start (a config without its person)
            raise
        try:
            while k < n_rows:
                now, late = self._wait_tick()
                out.ticks += 1
                out.late += late
                out.rate.tick(now)
                actions = self.operator.take()
                connected = self.page_connected()
                if connected != page_was:
                    what = (
                        "participant's page connected" if connected else "participant's page closed"
                    )
                    out.events.append({"t": k * dt, "event": what})
                    self.note(what)
                    page_was = connected
                if "abort" in actions:
                    out.status = "aborted"
                    out.events.append({"t": k * dt, "event": "aborted by the operator"})
                    out.trajectory = trajectory(k) if k >= 2 else None
                    self.note(f"block {block.index} aborted")
                    return out
                if "repeat" in actions:
                    out.status = "repeat"
                    out.events.append({"t": k * dt, "event": "repeat asked by the operator"})
                    self.note(f"block {block.index} will be repeated")
                    return out
                if "pause" in actions and mode == "block":
                    mode = "paused"
                    out.events.append({"t": k * dt, "event": "paused"})
                    self.note("paused")
                reading = self.person.latest()
                silent = reading is None or (
                    not self.person.simulated and now - reading.received > self.input_timeout
                )
                if mode == "block" and silent:
                    mode, held_since = "held", now
                    out.events.append({"t": k * dt, "event": "input stopped: follower held"})
                    self.note(f"input stopped at t = {k * dt:.2f} s: the follower is held")
                if mode == "held" and self.person.ended and not ended_told:
                    ended_told = True
                    what = "the recorded input ended before the block did"
                    out.events.append({"t": k * dt, "event": what})
                    self.note(what + ("" if self.unattended else ": repeat or abort"))
                    if self.unattended:
                        out.status = "aborted"
                        out.trajectory = trajectory(k) if k >= 2 else None
                        return out
                if mode == "held" and not silent and (self.unattended or "resume" in actions):
                    mode = "block"
                    q_prev = None  # the follower starts again from rest
                    ctrl.reset()
                    out.events.append(
                        {"t": k * dt, "event": f"input back after {now - held_since:.2f} s"}
                    )
                    self.note("input back: resumed")
                if mode == "paused" and ("resume" in actions or "start" in actions):
                    mode = "block"
                    q_prev = None
                    ctrl.reset()
                    out.events.append({"t": k * dt, "event": "resumed"})
                    self.note("resumed")
                if mode != "block":
                    if mode == "held":
                        out.held_ticks += 1
                    else:
                        out.paused_ticks += 1
                    note = "input stopped" if mode == "held" and silent else (
                        "input back: press resume" if mode == "held" else ""
                    )  # fmt: skip
                    self._idle_tick(mode, now, note, **status, target_index=int(index_rec[min(k, n)]) + 1,
                                    elapsed=k * dt)  # fmt: skip
                    continue

                # -- tick k of the block --
                assert reading is not None
                if first_count is None:
                    first_count = reading.count - 1
                out.samples_received = reading.count - first_count
                fresh = reading.count != last_count
                if fresh:
                    out.samples_used += 1
                else:
                    stale_rec[k] = 1.0
                    out.stale_rows += 1
                last_count = reading.count
                t_k = t_rec[k]
                x_d = xd_rec[k]
                target_i = int(index_rec[k])
                who = followers[target_i]
                if who != segment_follower:
                    out.segments.append((segment_start, k - 1, segment_follower))
                    segment_start, segment_follower = k, who
                    ctrl = scenarios[who].controller
                    ctrl.reset()
                    q_prev = None
                q = np.array(reading.q, dtype=float)
                occluded = reading.occluded
                if reading.occluded:
                    occl_rec[k] = 1.0
                    out.occluded_rows += 1
                if reading.held or not np.all(np.isfinite(q)):
                    held_rec[k] = 1.0  # the IK held its last pose (q); a pose not finite: ours
                    out.held_rows += 1
                    if not np.all(np.isfinite(q)):
                        q = last_person.copy() if last_person is not None else q_start.copy()
                if occluded != occluded_was:
                    what = (
                        f"markers not seen: {', '.join(occluded)}"
                        + (" (pose held)" if reading.held else "")
                        if occluded else "every marker seen again"
                    )  # fmt: skip
                    out.events.append({"t": k * dt, "event": what})
                    self.note(what)
                    occluded_was = occluded
                last_person = q.copy()
                if not live_hc:
                    q[foll_q] = q_follow
                J6 = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
                pos_rec[k] = data.oMf[fid].translation
                observed = None
                if q_prev is not None and qdot_prev is not None and J_prev is not None:
                    if not self.person.simulated:
                        step = pin.difference(model, q_prev, q) / dt
                        qdot_prev[person_v] = step[person_v]
                        qdot_rec[k - 1] = qdot_prev
                        vel_rec[k - 1] = J_prev[:3] @ qdot_prev
                    observed = (J_prev[:3] @ qdot_prev)[rows]
                qdot = qdot_rec[k]
                u = self.person.plan(q, x_d, float(t_k))
                if u is not None:
                    qdot[lead] = u
                elif qdot_prev is not None:
                    qdot[person_v] = qdot_prev[
                        person_v
                    ]  # the person's last velocity, until the next sample
                if live_hc:
                    pass  # the person moves the follower's joints too
                else:
                    if ctrl.knows_target:
                        ctrl.set_target(x_d)
                    try:
                        qdot[foll] = ctrl.step(q, observed, dt, qdot)
                    except MeasurementError as exc:
                        # the safety stage stopped the follower (a glitch of the input): it
                        # is held this tick and starts again from rest; the operator is told
                        qdot[foll] = 0.0
                        ctrl.reset()
                        reset_next = True
                        out.guard_stops += 1
                        out.events.append(
                            {"t": k * dt, "event": f"follower stopped by its guard: {exc}"}
                        )
                        self.note("follower stopped by its guard (held, restarted)")
                vF_rec[k] = ctrl.v_F
                if diag_names:
                    diag_rec[k] = ctrl.last_record
                vel_rec[k] = J6[:3] @ qdot
                q_rec[k] = q
                done = time.perf_counter()
                out.input_to_command.add((done - now) * 1e6)
                out.input_age.add(max(0.0, now - reading.received) * 1e6)
                chain, hand = self.view.points(q)
                self.shown = (chain, hand)
                self.last_q = q
                self._publish("block", {
                    "t_cmd": time.time(), "t": float(t_k), "chain": chain, "hand": hand,
                    "target": self.view.target(x_d, rows, q),
                })  # fmt: skip
                if self.push_lsl is not None:
                    self.push_lsl(
                        x_d, pos_rec[k, rows], q, condition_code, block.index, phase, target_i + 1
                    )
                self._send_status(
                    now,
                    mode="block",
                    note="",
                    **status,
                    target_index=target_i + 1,
                    elapsed=float(t_k),
                )
                if k < n:
                    self.person.advance(q, qdot, dt)
                    q_next = pin.integrate(model, q, qdot * dt)
                    q_follow = q_next[foll_q].copy()
                q_prev, J_prev, qdot_prev = q, J6.copy(), qdot.copy()
                if reset_next:
                    q_prev, reset_next = None, False
                k += 1
        except BaseException as exc:
            # what was recorded leaves with the exception (Ctrl-C, a fault): kept by the session
            out.status = "interrupted"
            out.trajectory = trajectory(k) if k >= 2 else None
            out.events.append({"t": k * dt, "event": f"stopped: {type(exc).__name__}"})
            exc.block_outcome = out  # type: ignore[attr-defined]
            self.current = None
            raise
        finally:
            quiet.__exit__()
        out.segments.append((segment_start, n_rows - 1, segment_follower))
        out.trajectory = trajectory(n_rows)
        self.current = None
        self.note(f"block {block.index} done")
        return out


def _q_indices(model: pin.Model, names: list[str]) -> np.ndarray:
    """Configuration indices of the joints ``names`` (all their coordinates)."""
    out: list[int] = []
    for name in names:
        j = model.joints[model.getJointId(name)]
        out.extend(range(j.idx_q, j.idx_q + j.nq))
    return np.asarray(out, dtype=int)


def _marker_quality(reading: Reading | None) -> dict[str, Any] | None:
    """The operator's marker quality: the markers not seen, the IK's residual [mm], the hold.

    ``residual_mm`` is ``None`` when no marker was seen (the RMS of nothing); ``held``: the
    seen markers did not determine every joint, the pose is held. ``None`` before the
    first sample.
    """
    if reading is None:
        return None
    residual = 1000.0 * reading.residual
    return {
        "occluded": list(reading.occluded),
        "residual_mm": residual if math.isfinite(residual) else None,
        "held": bool(reading.held),
    }


def _ms(h: LatencyHistogram | None) -> dict[str, float | None]:
    if h is None or h.n == 0:
        return {"p50": None, "p99": None}
    return {"p50": h.percentile(50) / 1e6, "p99": h.percentile(99) / 1e6}
