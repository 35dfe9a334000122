"""``pinfollow device``: a simulated device and person at the other end of the bridge.

:class:`Plant` is the kinematic loop of :func:`pinfollow.simulate` cut at the follower:
at tick ``k`` (``t_k = k·dt``) the config's leader (the paper's leader, a simulated
participant, a recording) moves the leader joints from ``q_k``, the follower joints move
at the velocity serve answered, and ``q_{k+1} = integrate(q_k, q̇_k·dt)``; the rows it
records are the run's rows (``tests/bridge/test_bridge_units.py`` drives it with the follower
in-process and gets :func:`~pinfollow.simulate`'s trajectory bit for bit).

:class:`Device` runs the plant in real time at ``rate`` (absolute deadlines, sleep then
spin): it sends each tick's measurement, waits for the answer until ``timeout`` after
the tick's start, and holds the follower joints (zero velocity) when none came in time.
Every command is checked before it moves anything (:meth:`Device.check_command`): the
sizes of the layout, finite numbers, each velocity within the follower joint's limit; a
command that fails is not applied (the follower held, ``invalid_commands`` counted). A
real device replaces this process, and should check as much.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..config import dump_config
from ..errors import PinfollowError
from ..law.limits import joint_limits
from ..sim import outputs
from ..sim.loop import leader_command
from ..sim.scenario import Scenario
from ..sim.trajectory import coordinate_names
from . import protocol as p
from .config import controller_of, layout_of
from .log import TrajectoryLog, finish_session
from .metrics import StreamMetrics
from .timing import LatencyHistogram, RateMeter, Ticker, peak_rss_mb, real_time_process
from .transport import DeviceEnd

#: Seconds between two HELLOs while serve does not answer.
HELLO_INTERVAL = 0.2
#: Send times kept to match answers to measurements (older answers count as dropped).
SEND_RING = 1 << 16
#: Seconds of ticks between two progress lines on stderr.
PROGRESS_EVERY = 5.0


class Plant:
    """The simulated chain and person, one tick at a time (the loop of :mod:`pinfollow.sim.loop`).

    Args:
        scenario: The config's scenario (its leader, model, task, schedule).
    """

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        model = scenario.robot.model
        self.model, self.data = model, model.createData()
        self.part = scenario.partition
        self.frame_id, self.rows = scenario.task.frame_id, scenario.task.axis_index
        self.dt = scenario.dt
        self.q_names = coordinate_names(model, "q", tangent=False)
        self.qdot_names = coordinate_names(model, "qdot", tangent=True)
        self.axes = list(scenario.task.axes)
        self.lead_shape = (self.part.n_leader,)
        cap = scenario.leader_speed_limit
        self.caps = None if cap is None else [float(c) for c in cap]
        self.reset()

    def reset(self) -> None:
        """Back to ``q0`` at tick 0; the leader reset."""
        self.scenario.leader.reset()
        self.q = np.array(self.scenario.q0, dtype=float)
        self.k = 0
        self.capped = 0  # ticks whose leader command the speed caps scaled down
        self.qdot = np.zeros(self.model.nv)
        self.last_qdot = np.zeros(self.model.nv)

    @property
    def t(self) -> float:
        """Time of the current tick [s]."""
        return self.k * self.dt

    def lead(self) -> None:
        """The leader's velocities for the current tick (from ``q_k`` and its target)."""
        t = self.t
        self.x_d = self.scenario.target_at(t)
        self.J6 = pin.computeFrameJacobian(
            self.model, self.data, self.q, self.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        self.pos = self.data.oMf[self.frame_id].translation.copy()
        self.qdot = np.zeros(self.model.nv)
        u_L, capped = leader_command(
            self.scenario.leader, self.q, self.x_d, t, self.lead_shape, self.caps
        )
        self.capped += capped
        self.qdot[self.part.leader_idx] = u_L

    def follow(self, qdot_F: np.ndarray, v_F: np.ndarray) -> np.ndarray:
        """Apply the follower's velocities, record the tick and integrate to the next one.

        Returns:
            The row of trajectory.csv for this tick (contract columns only).
        """
        qdot = self.qdot
        qdot[self.part.follower_idx] = qdot_F
        vel = self.J6[:3] @ qdot
        row = np.concatenate([
            [self.t], self.q, qdot, self.pos[self.rows], vel[self.rows], v_F, self.x_d,
        ])  # fmt: skip
        self.q = pin.integrate(self.model, self.q, qdot * self.dt)
        self.last_qdot = qdot
        self.k += 1
        return row

    def columns(self) -> list[str]:
        """The contract's columns of trajectory.csv."""
        cols = ["t", *self.q_names, *self.qdot_names]
        for prefix in ("x", "xdot", "vF", "xd"):
            cols += [f"{prefix}.{a}" for a in self.axes]
        return cols


class Device:
    """The simulated device in real time, talking to serve through ``end``.

    Args:
        scenario: The config at the device's rate (``dt = 1/rate``).
        end: The device's end of a transport.
        out: Output folder: a run folder (:class:`pinfollow.sim.outputs.RunWriter`),
            checked here, before anything runs.
        duration: Run time [s] (default: the config's duration).
        timeout: How long after a tick's start its answer may arrive [s] (default 0.9/rate).
        connect_timeout: How long to wait for serve's WELCOME before giving up [s].
        send_qdot: Measurements carry ``q̇`` (the velocity over the last tick).
        quiet: No progress lines on stderr.
        realtime: Ask for real-time scheduling of the loop's thread (SCHED_FIFO).
    """

    def __init__(
        self,
        scenario: Scenario,
        end: DeviceEnd,
        out: Path,
        *,
        duration: float | None = None,
        timeout: float | None = None,
        connect_timeout: float = 10.0,
        send_qdot: bool = False,
        quiet: bool = False,
        realtime: bool = False,
    ):
        self.out = outputs.check_out(out)
        self.scenario = scenario
        self.rate_hz = 1.0 / scenario.dt
        self.duration = scenario.duration if duration is None else float(duration)
        if not self.duration > 0:
            raise PinfollowError(
                f"--duration: expected a positive number of seconds, got {duration!r}"
            )
        self.timeout = 0.9 * scenario.dt if timeout is None else float(timeout)
        if not 0 < self.timeout:
            raise PinfollowError(
                f"--timeout: expected a positive number of seconds, got {timeout!r}"
            )
        self.connect_timeout = float(connect_timeout)
        self.end = end
        self.send_qdot = send_qdot
        self.quiet = quiet
        self.realtime = realtime
        self.layout = layout_of(scenario)
        self.plant = Plant(scenario)
        self.session = int.from_bytes(os.urandom(4), "little") or 1
        self.latency = LatencyHistogram()
        self.jitter = LatencyHistogram()
        self.rate = RateMeter()
        self.sent = self.received = self.late = self.held = self.hold_answers = 0
        self.invalid_commands = 0
        limits = controller_of(scenario).limits
        if limits is None:  # limits.enabled: false: the model's own velocity limits
            limits = joint_limits(scenario.robot.model, scenario.partition.follower_names)
        #: The largest |q̇_F| a command may carry, per follower coordinate [rad/s or m/s].
        self.max_speed = limits.velocity.copy()
        self.overruns = 0
        self.serve_byes = 0
        self.reconnects = 0
        self._sent_at = np.full(SEND_RING, np.nan)
        self._sent_seq = np.full(SEND_RING, -1, dtype=np.int64)
        self._stop = False
        self.connected = False
        self._tick_latency = math.nan
        self._t0_ns = time.perf_counter_ns()

    def say(self, text: str) -> None:
        """A progress line on stderr."""
        if not self.quiet:
            print(f"device: {text}", file=sys.stderr, flush=True)

    def stop(self, *_: object) -> None:
        """Stop at the next tick (a signal handler)."""
        self._stop = True

    def check_command(self, cmd: p.Command) -> str | None:
        """What is wrong with a command serve sent, or ``None`` when it may be applied.

        A command is applied only with ``n_fv`` velocities, ``n_fq`` positions and ``m``
        intent values, all finite, and every ``|q̇_F|`` within its joint's velocity limit.
        """
        lay = self.layout
        sizes = (cmd.qdot_F.shape, cmd.q_F.shape, cmd.v_F.shape)
        if sizes != ((lay.n_fv,), (lay.n_fq,), (lay.m,)):
            return f"sizes {sizes}, expected {lay.n_fv}, {lay.n_fq}, {lay.m} values"
        if not (
            np.isfinite(cmd.qdot_F).all() and np.isfinite(cmd.q_F).all()
            and np.isfinite(cmd.v_F).all()
        ):  # fmt: skip
            return "a value is not finite"
        over = np.flatnonzero(~(np.abs(cmd.qdot_F) <= self.max_speed))
        if over.size:
            i = int(over[0])
            return (
                f"qdot_F[{i}] = {cmd.qdot_F[i]:.6g} beyond the velocity limit {self.max_speed[i]:g}"
            )
        return None

    def _progress(self, ticks: int, n_ticks: int) -> None:
        """A progress line after ``ticks`` of the ``n_ticks`` ticks (every :data:`PROGRESS_EVERY` s)."""
        if self.quiet:
            return
        lat = self.latency.summary()
        self.say(
            f"{ticks / self.rate_hz:.1f} / {(n_ticks - 1) / self.rate_hz:.1f} s: {ticks} ticks, "
            f"{self.received - self.late} answered in time, {self.held} held"
            + (f", {self.invalid_commands} invalid commands" if self.invalid_commands else "")
            + (
                f"; latency p50 {lat['p50']:.0f} us, p99 {lat['p99']:.0f} us"
                if self.received
                else ""
            )
        )

    # -- connection -----------------------------------------------------------------------

    def _stamp(self, k: int) -> int:
        """Device time of tick ``k`` [ns]: when its ``q`` holds (the tick's deadline)."""
        return self._t0_ns + int(round(k * 1e9 / self.rate_hz))

    def connect(self) -> None:
        """HELLO until WELCOME (or give up after ``connect_timeout``).

        Raises:
            PinfollowError: Serve refused the layout or the rate, or did not answer.
        """
        give_up = time.perf_counter() + self.connect_timeout
        next_hello = 0.0
        while not self._stop:
            now = time.perf_counter()
            if now >= give_up:
                raise PinfollowError(
                    f"no answer from serve at {self.end.where} within {self.connect_timeout:g} s "
                    "(is `pinfollow serve` running there, with the same transport?)"
                )
            if now >= next_hello:
                self.end.hello(self.session, time.perf_counter_ns(), self.rate_hz, self.send_qdot)
                next_hello = now + HELLO_INTERVAL
            msg = self.end.receive(min(0.05, max(give_up - now, 0.0)))
            if isinstance(msg, p.Welcome) and msg.header.session == self.session:
                self._check_welcome(msg)
                self.connected = True
                return
            if isinstance(msg, p.Reject):
                self._on_reject(msg)

    def _check_welcome(self, msg: p.Welcome) -> None:
        lay = self.layout
        if (msg.n_fv, msg.n_fq, msg.m, msg.layout_hash) != (lay.n_fv, lay.n_fq, lay.m, lay.hash):
            raise PinfollowError(
                f"serve at {self.end.where} runs another layout ({msg.layout_hash.hex()}, "
                f"this device {lay.hash_hex}): start both with the same config"
            )
        self.say(f"connected to {self.end.where}, session {self.session:08x}, {self.rate_hz:g} Hz")

    def _on_reject(self, msg: p.Reject) -> None:
        if msg.reason in (p.RejectReason.LAYOUT, p.RejectReason.RATE, p.RejectReason.VERSION):
            raise PinfollowError(f"serve at {self.end.where} refused this device: {msg.text}")
        # BUSY or NO_SESSION: keep asking (a new serve, a session that has not timed out)
        self.connected = False

    # -- the loop ---------------------------------------------------------------------------

    def run(self) -> dict[str, Any]:
        """Connect, run ``duration`` seconds of ticks, write the run folder.

        Returns:
            The timing figures (timing.json).
        """
        plant = self.plant
        n_ticks = int(round(self.duration * self.rate_hz)) + 1
        extra = ["bridge.held", "bridge.latency_us", "bridge.flags"]
        writer = outputs.RunWriter(self.out, outputs.DEVICE).open()
        try:
            log = TrajectoryLog(writer.file(outputs.TRAJECTORY), plant.columns() + extra)
        except BaseException:
            writer.discard()
            self.end.close()
            raise
        s = self.scenario
        metrics = StreamMetrics(plant.q_names, plant.qdot_names, len(s.targets), s.dt)
        lay = self.layout
        zero_F = np.zeros(lay.n_fv)
        v_F = np.zeros(lay.m)
        plant.lead()  # compile the leader's tick now, not at the first tick of the run
        plant.reset()
        problem = real_time_process(self.realtime)  # after the log's writer thread started
        if problem:
            self.say(f"warning: {problem}")
        failure: BaseException | None = None
        try:
            self.connect()
            ticker = Ticker(self.rate_hz)
            start = ticker.start()
            self._t0_ns = time.perf_counter_ns()
            next_hello = 0.0
            every = max(int(round(PROGRESS_EVERY * self.rate_hz)), 1)
            for k in range(n_ticks):
                if self._stop:
                    break
                deadline = ticker.deadline(k)
                now = ticker.wait(deadline)
                self.rate.tick(now)
                self.jitter.add((now - deadline) * 1e6)
                if now - deadline > ticker.period:
                    self.overruns += 1
                if not self.connected and now >= next_hello:
                    self.end.hello(
                        self.session, time.perf_counter_ns(), self.rate_hz, self.send_qdot
                    )
                    next_hello = now + HELLO_INTERVAL
                qdot_meas = plant.last_qdot if self.send_qdot else None
                self.end.measurement(self.session, k, self._stamp(k), plant.q, qdot_meas)
                sent = time.perf_counter()
                i = k % SEND_RING
                self._sent_at[i], self._sent_seq[i] = sent, k
                self.sent += 1
                # wait first, compute the leader after: its velocities depend on q_k only,
                # and the answer's arrival is then timed when it comes, not when the
                # device is free to read it
                cmd = self._await(k, deadline + self.timeout)
                plant.lead()
                problem = (
                    None if cmd is None or cmd.header.flags & p.HOLD else self.check_command(cmd)
                )
                if problem is not None:
                    self.invalid_commands += 1
                    if self.invalid_commands == 1 or self.invalid_commands % 1000 == 0:
                        self.say(
                            f"tick {k}: command not applied ({problem}); the follower is "
                            f"held ({self.invalid_commands} invalid so far)"
                        )
                if cmd is not None and problem is None and not cmd.header.flags & p.HOLD:
                    qdot_F, v_F = cmd.qdot_F, cmd.v_F
                    held = 0.0
                else:
                    qdot_F, held = zero_F, 1.0
                    self.held += 1
                    if (
                        cmd is not None
                        and np.isfinite(cmd.v_F).all()
                        and cmd.v_F.shape == v_F.shape
                    ):
                        v_F = cmd.v_F
                latency = self._tick_latency if cmd is not None else math.nan
                flags = float(cmd.header.flags) if cmd is not None else math.nan
                row = plant.follow(qdot_F, v_F)
                log.append(np.concatenate([row, [held, latency, flags]]))
                self._add_metrics(metrics, row)
                if (k + 1) % every == 0:
                    self._progress(k + 1, n_ticks)
            self._drain(time.perf_counter() + self.timeout)
            self.end.bye(self.session, plant.k, self._stamp(plant.k) if plant.k else 0)
            self.elapsed = time.perf_counter() - start
        except BaseException as exc:
            failure = exc
            raise
        finally:
            self.end.close()
            timing = self.timing()
            finish_session(writer, log, metrics.result(), timing, dump_config(s.config), failure)
        return timing

    def _add_metrics(self, metrics: StreamMetrics, row: np.ndarray) -> None:
        nq, nv, m = self.layout.nq, self.layout.nv, self.layout.m
        a = 1 + nq + nv
        metrics.add(
            row[0], row[1 : 1 + nq], row[1 + nq : a], row[a : a + m], row[a + m : a + 2 * m],
            row[a + 3 * m : a + 4 * m],
        )  # fmt: skip

    def _await(self, k: int, until: float) -> p.Command | None:
        """Read serve's messages until the answer to tick ``k`` or ``until`` [s]."""
        while True:
            left = until - time.perf_counter()
            msg = self.end.receive(max(left, 0.0)) if left > 0 else self.end.receive(0.0)
            if msg is None:
                return None
            got = self._take(msg, k)
            if got is not None:
                return got
            if left <= 0:
                return None

    def _take(self, msg: Any, k: int) -> p.Command | None:
        """Handle one message; returns it when it is the answer to tick ``k``."""
        if isinstance(msg, p.Command):
            seq = msg.header.seq
            i = seq % SEND_RING
            if msg.header.session != self.session or self._sent_seq[i] != seq:
                return None  # not ours, or answered already (a duplicate)
            latency = (time.perf_counter() - self._sent_at[i]) * 1e6
            self._sent_seq[i] = -1
            self.received += 1
            self.latency.add(latency)
            self.connected = True
            if seq == k:
                self._tick_latency = latency
                if msg.header.flags & p.HOLD:
                    self.hold_answers += 1
                return msg
            self.late += 1
            return None
        if isinstance(msg, p.Reject):
            if msg.reason == p.RejectReason.NO_SESSION and self.connected:
                self.say("serve does not know this session (restarted?): saying HELLO again")
                self.reconnects += 1
            self._on_reject(msg)
        elif isinstance(msg, p.Bye) and msg.header.session == self.session:
            self.serve_byes += 1
            self.say("serve said BYE: holding the follower, saying HELLO until it is back")
            self.connected = False
        elif isinstance(msg, p.Welcome) and msg.header.session == self.session:
            self.connected = True
        return None

    def _drain(self, until: float) -> None:
        """Collect the answers still on the way after the last tick (counted as late)."""
        while time.perf_counter() < until:
            msg = self.end.receive(max(until - time.perf_counter(), 0.0))
            if msg is None:
                return
            self._take(msg, -1)

    def timing(self) -> dict[str, Any]:
        """timing.json of the device (see docs/bridge.md)."""
        drift = self.rate.drift()
        return {
            "side": "device",
            "rate_hz": self.rate.rate(),
            "latency_us": self.latency.summary(),
            "sent": self.sent,
            "received": self.received,
            "dropped": self.sent - self.received,
            "late": self.late,
            "latency_is": "measurement sent to its command received, on the device",
            "target_rate_hz": self.rate_hz,
            "ticks": self.plant.k,
            "in_time": self.received - self.late,
            "held": self.held,
            "invalid_commands": self.invalid_commands,  # answered in time, refused: held
            "hold_answers": self.hold_answers,  # answered in time, but with HOLD
            "timeout_s": self.timeout,
            "tick_start_late_us": self.jitter.summary(),
            "overruns": self.overruns,
            "rate_drift": drift,
            "reconnects": self.reconnects,
            "serve_byes": self.serve_byes,
            "peak_rss_mb": peak_rss_mb(),
        }
