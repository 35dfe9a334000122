"""``pinfollow serve``: the follower side of the bridge.

For each measurement of the session's device (tick ``seq``, device time ``t``, ``q`` and
optionally ``q̇``) serve

1. observes the task velocity: ``ẋ = J(q) q̇`` when the measurement carries ``q̇``,
   else ``(x(q) − x(q_prev)) / (t − t_prev)`` from the last measurement used;
2. runs the guarded follower (:func:`~pinfollow.bridge.config.controller_of`):
   ``q̇_F = step(q, ẋ, t − t_prev, q̇)`` — eq. 6 behind the limits and the fault checks of
   docs/safety.md;
3. answers ``q̇_F``, the follower positions one nominal tick later
   (``integrate(q, q̇_F·dt)``) and ``v_F``, with ``seq`` and ``t`` echoed.

Measurements that cannot be used are counted and answered with a HOLD (zero velocity,
the last accepted positions) without reaching the follower: a NaN, a duplicate, one older
than the last used, one absurdly far ahead (:data:`SEQ_WINDOW`), one of another session.
A measurement the guard finds faulty is answered with a HOLD too, and is *rejected*: it
never becomes the reference of the next velocity estimate, nor the positions a HOLD
carries; after a guard stop the estimate restarts from the next accepted measurement.
Datagrams that are not messages are counted and dropped. When no measurement has come
for ``watchdog`` seconds, serve records a link loss and resets the follower (its estimate
``v_F`` returns to zero, so no stale intent acts when the link returns); the session
resumes with the next measurement, whatever its seq.

Nothing a datagram holds ends serve: a HELLO serve cannot run is a REJECT and a counter,
the controllers of the rates asked for are built from the scenario loaded at start and
kept for at most :data:`MAX_RATES` rates, and an output that cannot be written (a full
disk) stops the log, not the follower's service.
"""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..config import dump_config
from ..control.guard import Guard
from ..errors import MeasurementError, PinfollowError
from ..sim import outputs
from ..sim.scenario import Scenario
from ..sim.trajectory import coordinate_names
from . import protocol as p
from .config import (
    check_rate,
    controller_of,
    layout_of,
    load_bridge_scenario,
    scenario_at_rate,
)
from .defaults import DEFAULT_WATCHDOG
from .log import TrajectoryLog, finish_session
from .metrics import StreamMetrics
from .timing import LatencyHistogram, RateMeter, peak_rss_mb, real_time_process
from .transport import Peer, ServeEnd

#: At most one REJECT per this interval [s] (no amplification of a flood).
REJECT_INTERVAL = 0.05
#: Longest wait of one receive call [s]: how soon a stop or the watchdog is noticed.
POLL = 0.02
#: Events kept for timing.json (sessions, link losses, resumptions); later ones are counted only.
MAX_EVENTS = 1000
#: Rates whose controllers serve keeps (the least recently used beyond these is dropped).
MAX_RATES = 8
#: A measurement more than ``max(SEQ_WINDOW, 4·rate·watchdog)`` ahead of the last one
#: used while the link is live is refused (``seq_jump``): no device skips that many ticks
#: without its link counting as lost first.
SEQ_WINDOW = 1000


@dataclass
class Counters:
    """What serve saw, for timing.json."""

    received: int = 0
    sent: int = 0
    dropped: int = 0
    late: int = 0
    sessions: int = 0
    link_losses: int = 0
    guard_stops: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    hellos_refused: dict[str, int] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)

    def reject(self, kind: str) -> None:
        """Count one unusable packet of ``kind``."""
        self.rejected[kind] = self.rejected.get(kind, 0) + 1

    def event(self, wall: float, session: int, what: str) -> None:
        """Keep an event (``wall``: seconds since serve started)."""
        if len(self.events) < MAX_EVENTS:
            self.events.append(
                {"wall_s": round(wall, 6), "session": f"{session:08x}", "event": what}
            )


@dataclass
class Session:
    """One device's connection.

    Attributes:
        id: Session id (the device's).
        peer: Where its messages come from.
        rate_hz: Its tick rate [Hz].
        scenario: The config at that rate.
        controller: The guarded follower.
        time_offset: Log time of the session's first measurement [s].
    """

    id: int
    peer: Peer
    rate_hz: float
    scenario: Scenario
    controller: Guard
    time_offset: float = 0.0
    first_stamp: int | None = None
    last_seq: int = -1
    last_rx: float = 0.0
    idle: bool = False
    prev: tuple[int, np.ndarray, np.ndarray] | None = None  # (stamp, q, x)
    reset_pending: bool = True
    hold_q: np.ndarray | None = None
    min_delay: float = math.inf


class Server:
    """The follower side: one session at a time, as many in a row as devices connect.

    Args:
        config: The YAML config.
        overrides: ``KEY=VALUE`` overrides.
        make_end: Builds serve's end of the transport: ``make_end(layout)``.
        out: Output folder: a run folder (:class:`pinfollow.sim.outputs.RunWriter`),
            checked before anything starts.
        watchdog: Silence after which the link is lost [s].
        duration: Stop after this long [s] (``None``: until SIGTERM/Ctrl-C).
        view: Show the connection in the MeshCat viewer.
        quiet: No progress lines on stderr.
        realtime: Ask for real-time scheduling of the loop's thread (SCHED_FIFO).
    """

    def __init__(
        self,
        config: str | Path,
        overrides: Sequence[str],
        make_end: Any,
        out: Path,
        *,
        watchdog: float = DEFAULT_WATCHDOG,
        duration: float | None = None,
        view: bool = False,
        quiet: bool = False,
        realtime: bool = False,
    ):
        if not (watchdog > 0 and math.isfinite(watchdog)):
            raise PinfollowError(
                f"--watchdog: expected a positive number of seconds, got {watchdog!r}"
            )
        if duration is not None and not duration > 0:
            raise PinfollowError(
                f"--duration: expected a positive number of seconds, got {duration!r}"
            )
        self.config_path = Path(config)
        self.overrides = list(overrides)
        self.out = outputs.check_out(out)
        self.scenario = load_bridge_scenario(config, overrides)
        self._start = self.scenario  # what serve loaded: every rate's controller comes from it
        self._by_rate: dict[float, Scenario] = {1.0 / self.scenario.dt: self.scenario}
        self.layout = layout_of(self.scenario)
        self.watchdog = float(watchdog)
        self.duration = duration
        self.view = view
        self.quiet = quiet
        self.realtime = realtime
        self.counters = Counters()
        self.latency = LatencyHistogram()
        self.rate = RateMeter()
        self.session: Session | None = None
        self._stop = False
        self._next_reject = 0.0
        self._guard_totals: dict[str, int] = {}
        model = self.scenario.robot.model
        self._model, self._data = model, model.createData()
        self._fid = self.scenario.task.frame_id
        self._rows = self.scenario.task.axis_index
        self._v = np.zeros(model.nv)
        self._warm_up(self.scenario)
        self._make_end = make_end
        self.end: ServeEnd = make_end(self.layout)
        self._writer = outputs.RunWriter(self.out, outputs.SERVE).open()
        try:
            self._log, self._metrics = self._open_log()
        except BaseException:
            self._writer.discard()
            self.end.close()
            raise
        self._pending: np.ndarray | None = None  # the last row, waiting for the next q
        self._log_error: OSError | None = None
        self._pending_meta: tuple[float, np.ndarray, bool] | None = None  # (t, q, gap_before)
        self._viewer: Any = None
        self._frames = 0
        self._last_t = 0.0
        self.started = time.perf_counter()

    # -- set-up -------------------------------------------------------------------------

    @staticmethod
    def _warm_up(scenario: Scenario) -> None:
        """Compile the follower's tick before the first device arrives."""
        c = controller_of(scenario)
        q = np.array(scenario.q0, dtype=float)
        c.reset()
        c.step(q, None, scenario.dt)
        c.step(q, np.zeros(scenario.task.dim), scenario.dt)
        c.reset()

    def _open_log(self) -> tuple[TrajectoryLog, StreamMetrics]:
        s, model = self.scenario, self._model
        axes = list(s.task.axes)
        self._q_names = coordinate_names(model, "q", tangent=False)
        self._qdot_names = coordinate_names(model, "qdot", tangent=True)
        diag = list(controller_of(s).diagnostic_names)
        cmd = [f"cmd.{self._qdot_names[i][5:]}" for i in self.layout.follower_v]
        cols = ["t", *self._q_names, *self._qdot_names]
        for prefix in ("x", "xdot", "vF", "xd"):
            cols += [f"{prefix}.{a}" for a in axes]
        cols += [*diag, *cmd, "bridge.session", "bridge.seq", "bridge.flags"]
        self._diag_n = len(diag)
        self._fault_i = diag.index("fault") if "fault" in diag else -1
        self._sat_i = [i for i, n in enumerate(diag) if n.startswith("sat.") and n != "sat.deficit"]
        self._sig = (
            (diag.index("sigma_leader"), diag.index("sigma_task"))
            if "sigma_leader" in diag
            else None
        )
        guard = s.config["guard"]
        metrics = StreamMetrics(
            self._q_names,
            self._qdot_names,
            len(s.targets),
            s.dt,
            singular_threshold=guard["singular_threshold"] if self._sig else None,
            stall_window=guard["stall_window"],
        )
        return TrajectoryLog(self._writer.file(outputs.TRAJECTORY), cols), metrics

    def scenario_at(self, rate_hz: float) -> Scenario:
        """The config at ``rate_hz``, from the scenario loaded at start (nothing read again).

        At most :data:`MAX_RATES` rates are kept, the least recently used dropped first.

        Raises:
            PinfollowError: The rate cannot be run.
        """
        s = self._by_rate.pop(rate_hz, None)
        if s is None:
            s = scenario_at_rate(self._start, rate_hz)
            self._warm_up(s)
        self._by_rate[rate_hz] = s  # the most recently used last
        while len(self._by_rate) > MAX_RATES:
            del self._by_rate[next(iter(self._by_rate))]
        return s

    def say(self, text: str) -> None:
        """A progress line on stderr (a stderr that cannot be written does not stop serve)."""
        if not self.quiet:
            with contextlib.suppress(OSError, ValueError):
                print(f"serve: {text}", file=sys.stderr, flush=True)

    # -- the loop -----------------------------------------------------------------------

    def stop(self, *_: object) -> None:
        """Stop at the next turn of the loop (a signal handler)."""
        self._stop = True

    def run(self) -> dict[str, Any]:
        """Serve until ``duration`` or :meth:`stop`; write the run folder.

        Returns:
            The timing figures (timing.json).
        """
        start = time.perf_counter()
        end_at = math.inf if self.duration is None else start + self.duration
        self.started = start
        with self._viewing():
            problem = real_time_process(self.realtime)  # after the helper threads started
            if problem:
                self.say(f"warning: {problem}")
            try:
                while not self._stop:
                    now = time.perf_counter()
                    if now >= end_at:
                        break
                    got = self.end.receive(min(POLL, end_at - now))
                    t_rx = time.perf_counter()
                    if got is not None:
                        self._handle(got[0], got[1], t_rx)
                    self._watch(t_rx)
            except BaseException as exc:
                self._shutdown(failure=exc)
                raise
            self._shutdown()
        return self.timing()

    def _watch(self, now: float) -> None:
        s = self.session
        if s is not None and not s.idle and now - s.last_rx > self.watchdog:
            self.counters.link_losses += 1
            self.counters.event(now - self.started, s.id, "link lost")
            self.say(
                f"link lost: no measurement of session {s.id:08x} for {self.watchdog:g} s "
                "(follower reset; waiting for the device)"
            )
            self._end_segment(s)
            s.idle = True

    def _end_segment(self, s: Session) -> None:
        """Close the log's segment and reset the follower (no stale intent)."""
        self._flush_pending(None)
        self._reset(s)
        s.prev = None

    def _reset(self, s: Session) -> None:
        for key, v in s.controller.summary().items():
            self._guard_totals[key] = self._guard_totals.get(key, 0) + int(v)
        s.controller.reset()
        s.reset_pending = True

    def _handle(self, msg: p.Message | p.PacketError, peer: Peer, t_rx: float) -> None:
        if isinstance(msg, p.Measurement):
            self._measurement(msg, peer, t_rx)
        elif isinstance(msg, p.PacketError):
            self.counters.reject(msg.kind)
            if msg.kind == "version":
                self._reject(
                    peer,
                    0,
                    0,
                    0,
                    p.RejectReason.VERSION,
                    f"serve speaks version {p.VERSION}: {msg}",
                )
        elif isinstance(msg, p.Hello):
            self._hello(msg, peer, t_rx)
        elif isinstance(msg, p.Bye):
            s = self.session
            if s is not None and msg.header.session == s.id and peer == s.peer:
                self.say(f"session {s.id:08x} ended by the device (BYE)")
                self.counters.event(t_rx - self.started, s.id, "bye")
                self._end_segment(s)
                self.session = None
                self.end.prefer(None)
            else:
                self.counters.reject("foreign")
        else:  # a message only serve sends
            self.counters.reject("unexpected_type")

    def _reject(
        self, peer: Peer, session: int, seq: int, stamp: int, reason: int, text: str
    ) -> None:
        now = time.perf_counter()
        if now >= self._next_reject:
            self._next_reject = now + REJECT_INTERVAL
            self.end.reject(peer, session, seq, stamp, reason, text)

    def _hello(self, msg: p.Hello, peer: Peer, t_rx: float) -> None:
        h, lay = msg.header, self.layout
        s = self.session
        if s is not None and h.session == s.id and peer == s.peer:  # our WELCOME was lost
            self.end.welcome(peer, s.id, h.stamp_ns, s.rate_hz, self.watchdog)
            return
        problem = None
        if (msg.nq, msg.nv, msg.layout_hash) != (lay.nq, lay.nv, lay.hash):
            reason, kind = p.RejectReason.LAYOUT, "layout"
            problem = (
                f"layout {msg.layout_hash.hex()} (nq {msg.nq}, nv {msg.nv}) is not serve's "
                f"{lay.hash_hex} (nq {lay.nq}, nv {lay.nv}; joints: "
                + ", ".join(f"{n} {a} {b} {r}" for n, a, b, r in lay.joints)
                + ")"
            )
        else:
            try:
                rate = check_rate(msg.rate_hz, "rate")
            except PinfollowError as exc:
                reason, kind, problem = p.RejectReason.RATE, "rate", str(exc)
        if problem is None and s is not None and not s.idle:
            reason, kind = p.RejectReason.BUSY, "busy"
            problem = (
                f"session {s.id:08x} is live; try again after {self.watchdog:g} s of its silence"
            )
        if problem is not None:
            self.counters.hellos_refused[kind] = self.counters.hellos_refused.get(kind, 0) + 1
            self._reject(peer, h.session, 0, h.stamp_ns, reason, problem)
            return
        try:
            scenario = self.scenario_at(rate)
        except PinfollowError as exc:
            self.counters.hellos_refused["rate"] = self.counters.hellos_refused.get("rate", 0) + 1
            self._reject(peer, h.session, 0, h.stamp_ns, p.RejectReason.RATE, str(exc))
            self.say(f"HELLO of session {h.session:08x} at {rate:g} Hz refused: {exc}")
            return
        if s is not None:
            self._end_segment(s)
        self.end.prefer(None)
        controller = controller_of(scenario)
        controller.reset()
        offset = self._log_time(t_rx)
        self.session = Session(
            h.session, peer, rate, scenario, controller, time_offset=offset, last_rx=t_rx
        )
        self.scenario = scenario
        self.counters.sessions += 1
        self.counters.event(t_rx - self.started, h.session, f"session at {rate:g} Hz from {peer}")
        self.end.prefer(peer)
        self.end.welcome(peer, h.session, h.stamp_ns, rate, self.watchdog)
        self.say(f"session {h.session:08x} from {peer} at {rate:g} Hz")

    def _log_time(self, t_rx: float) -> float:
        """Log time of a new session: after the last row written, by the wall-clock gap."""
        if self._pending_meta is None and self._log.rows == 0:  # the first session
            return 0.0
        return max(self._last_t + self.scenario.dt, t_rx - self.started)

    def _measurement(self, msg: p.Measurement, peer: Peer, t_rx: float) -> None:
        h = msg.header
        s = self.session
        c = self.counters
        if s is None or h.session != s.id or peer != s.peer:
            c.reject("foreign")
            self._reject(
                peer,
                h.session,
                h.seq,
                h.stamp_ns,
                p.RejectReason.NO_SESSION,
                "no session: send HELLO first",
            )
            return
        c.received += 1
        if s.idle or s.last_seq < 0:
            pass  # the first of a session or after a link loss: any seq starts the count
        elif h.seq <= s.last_seq:
            c.reject("duplicate" if h.seq == s.last_seq else "out_of_order")
            self._hold(s, h, p.HOLD | p.STALE, t_rx)
            return
        elif h.seq - s.last_seq > max(SEQ_WINDOW, 4.0 * s.rate_hz * self.watchdog):
            c.reject("seq_jump")  # no live device skips that many ticks: not its seq
            self._hold(s, h, p.HOLD | p.STALE, t_rx)
            return
        else:
            c.dropped += h.seq - s.last_seq - 1
        s.last_seq = h.seq
        s.last_rx = t_rx
        if s.idle:
            s.idle = False
            self.say(f"session {s.id:08x}: measurements are back (seq {h.seq})")
            c.event(t_rx - self.started, s.id, f"resumed at seq {h.seq}")
        q, qdot = msg.q, msg.qdot
        if not (np.isfinite(q).all() and (qdot is None or np.isfinite(qdot).all())):
            c.reject("nan")
            self._hold(s, h, p.HOLD | p.FAULT, t_rx)
            return
        self._follow(s, h, q, qdot, t_rx)

    def _hold(self, s: Session, h: p.Header, flags: int, t_rx: float) -> None:
        lay = self.layout
        q_F = s.hold_q if s.hold_q is not None else np.full(lay.n_fq, np.nan)
        self.end.command(
            s.peer, s.id, h.seq, h.stamp_ns, flags, np.zeros(lay.n_fv), q_F, s.controller.v_F
        )
        self.counters.sent += 1
        self.latency.add((time.perf_counter() - t_rx) * 1e6)

    def _follow(
        self, s: Session, h: p.Header, q: np.ndarray, qdot: np.ndarray | None, t_rx: float
    ) -> None:
        model, data, lay = self._model, self._data, self.layout
        dt0 = 1.0 / s.rate_hz
        J6 = pin.computeFrameJacobian(model, data, q, self._fid, pin.LOCAL_WORLD_ALIGNED)
        x = data.oMf[self._fid].translation[self._rows]
        if s.prev is None:  # the first tick of a segment: nothing observed yet
            dt = dt0
            xdot = None if qdot is None else J6[self._rows] @ qdot
        else:
            dt = (h.stamp_ns - s.prev[0]) * 1e-9  # the guard judges it (dt fault)
            if qdot is not None:
                xdot = J6[self._rows] @ qdot
            else:
                xdot = (x - s.prev[2]) / dt if dt > 0 else None
        flags = p.RESET if s.reset_pending else 0
        s.reset_pending = False
        c = s.controller
        try:
            u = c.step(q, xdot, dt, qdot)
        except MeasurementError:
            # a guard stop: the measurement is rejected, the follower reset, and the
            # estimate restarts from the next accepted measurement (as after a link loss)
            self.counters.guard_stops += 1
            self.say(
                f"session {s.id:08x} seq {h.seq}: measurement fault ({c.last_fault}); "
                "answered HOLD, the follower's estimate is reset and starts again from the "
                "next accepted measurement"
            )
            self._end_segment(s)
            self._hold(s, h, flags | p.HOLD | p.FAULT, t_rx)
            return
        record = c.last_record
        if self._fault_i >= 0 and record[self._fault_i] != 0:
            # a fault the guard rode out (guard.max_consecutive_faults > 0): rejected all
            # the same; the reference of the next estimate stays the last accepted one
            self._hold(s, h, flags | p.HOLD | p.FAULT, t_rx)
            return
        if any(record[i] > 0 for i in self._sat_i):
            flags |= p.SATURATED
        # relative one-way delay of an accepted measurement: clock offset removed by the
        # least delay seen
        delay = t_rx - h.stamp_ns * 1e-9
        if delay < s.min_delay:
            s.min_delay = delay
        elif delay - s.min_delay > dt0:
            self.counters.late += 1
        v = self._v
        v[lay.follower_v] = u
        q_next = pin.integrate(model, q, v * dt0)
        v[lay.follower_v] = 0.0
        q_F = q_next[lay.follower_q]
        self.end.command(s.peer, s.id, h.seq, h.stamp_ns, flags, u, q_F, c.v_F)
        self.counters.sent += 1
        self.latency.add((time.perf_counter() - t_rx) * 1e6)
        self.rate.tick(t_rx)
        s.hold_q = q[lay.follower_q].copy()
        # the log (after the answer: off the latency path)
        if s.first_stamp is None:
            s.first_stamp = h.stamp_ns
        t_session = (h.stamp_ns - s.first_stamp) * 1e-9
        t_log = s.time_offset + t_session
        gap = s.prev is None
        logged = self._pending is not None or self._log.rows > 0
        if logged and not t_log > self._last_t:
            # the device's clock went back (or stood still): the log's time goes on from
            # its last row, one tick later, and the rows on both sides are not one step
            s.time_offset += self._last_t + dt0 - t_log
            t_log = self._last_t + dt0
            gap = True
        self._flush_pending(None if gap else (q, xdot, t_log))
        s.prev = (h.stamp_ns, q.copy(), x.copy())
        x_d = s.scenario.target_at(t_session)
        row = np.concatenate([
            [t_log], q, np.zeros(lay.nv), x, np.zeros(lay.m), c.v_F, x_d,
            record, u, [s.id, h.seq, flags],
        ])  # fmt: skip
        self._pending = row
        self._pending_meta = (t_log, q.copy(), gap)
        self._last_t = t_log
        if self._viewer is not None:
            self._viewer(self._frames, t_log, q)
            self._frames += 1

    def _flush_pending(self, nxt: tuple[np.ndarray, np.ndarray | None, float] | None) -> None:
        """Write the waiting row; with the next ``(q, ẋ, t)`` its velocities over the step.

        Without a next measurement (the segment ends: link loss, BYE, the end) the row's
        ``qdot`` and ``xdot`` stay zero: nothing was observed after it.
        """
        row, meta = self._pending, self._pending_meta
        if row is None or meta is None:
            return
        t, q, gap_before = meta
        lay = self.layout
        nq, nv, m = lay.nq, lay.nv, lay.m
        i_qdot, i_x = 1 + nq, 1 + nq + nv
        i_xdot = i_x + m
        if nxt is not None:
            q_next, xdot, t_next = nxt
            if t_next > t:
                row[i_qdot : i_qdot + nv] = pin.difference(self._model, q, q_next) / (t_next - t)
            if xdot is not None:
                row[i_xdot : i_xdot + m] = xdot
        if self._log_error is None:
            try:
                self._log.append(row)
            except OSError as exc:  # a full disk: the log stops, the follower's service goes on
                self._log_error = exc
                self.say(
                    f"error: trajectory.csv cannot be written ({exc}); the follower keeps "
                    f"serving, the log ends near row {self._log.rows}"
                )
        s_i = i_xdot + 3 * m  # past xdot, vF and xd: the diagnostics
        sig = self._sig
        self._metrics.add(
            t,
            q,
            row[i_qdot : i_qdot + nv],
            row[i_x : i_x + m],
            row[i_xdot : i_xdot + m],
            row[i_xdot + 2 * m : i_xdot + 3 * m],
            sigma_leader=float(row[s_i + sig[0]]) if sig else math.nan,
            sigma_task=float(row[s_i + sig[1]]) if sig else math.nan,
            gap_before=gap_before,
        )
        self._pending = self._pending_meta = None

    # -- the end ------------------------------------------------------------------------

    @contextlib.contextmanager
    def _viewing(self) -> Iterator[None]:
        if not self.view:
            yield
            return
        from ..config import load_config
        from ..viz import live_viewer

        shown = load_config(self.config_path, self.overrides, with_visuals=True)
        with live_viewer(shown, speed=math.inf) as on_step:
            self._viewer = on_step
            try:
                yield
            finally:
                self._viewer = None

    def _shutdown(self, failure: BaseException | None = None) -> None:
        s = self.session
        try:
            if s is not None:
                if not s.idle:
                    self.end.bye(s.peer, s.id, max(s.last_seq, 0), 0)
                self._end_segment(s)
        finally:
            self.end.close()
            finish_session(
                self._writer,
                self._log,
                self._metrics.result(),
                self.timing(),
                dump_config(self.scenario.config),
                failure,
            )

    def timing(self) -> dict[str, Any]:
        """timing.json of serve (see docs/bridge.md)."""
        c = self.counters
        guard = dict(self._guard_totals)
        if self.session is not None:
            for key, v in self.session.controller.summary().items():
                guard[key] = guard.get(key, 0) + int(v)
        return {
            "side": "serve",
            "rate_hz": self.rate.rate(),
            "latency_us": self.latency.summary(),
            "sent": c.sent,
            "received": c.received,
            "dropped": c.dropped,
            "late": c.late,
            "latency_is": "serve's time from a measurement's arrival to its answer sent",
            "sessions": c.sessions,
            "link_losses": c.link_losses,
            "guard_stops": c.guard_stops,
            "rejected": dict(sorted(c.rejected.items())),
            "hellos_refused": dict(sorted(c.hellos_refused.items())),
            "guard": guard,
            "watchdog_s": self.watchdog,
            "events": list(c.events),
            "peak_rss_mb": peak_rss_mb(),
        }


def install_stop_handlers(stop: Any) -> None:
    """SIGTERM and SIGINT (Ctrl-C) call ``stop``: the loop ends and writes its files."""
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
