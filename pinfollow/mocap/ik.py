"""Marker-based inverse kinematics: joint angles from marker positions, frame by frame.

For each frame, the configuration that minimises ``Σ_m w_m ‖x_m(q) − x̂_m‖²`` over the
markers seen in that frame, within the joint limits (what OpenSim's IK tool does),
starting from the previous frame's solution:

* **Solver**: Levenberg–Marquardt on ``r(q) = √w (x(q) − x̂)`` with Marquardt's scaling,
  ``(A + λ diag A) δ = −g``, ``A = JᵀWJ``, ``g = JᵀWr``; a step that lowers the cost is
  taken and λ shrinks tenfold, one that does not is refused and λ grows tenfold. Box
  limits by projection with an active set: a coordinate at a limit whose gradient pushes
  it outward is held out of the step, the others move and are clipped to their limits.
  It stops when a step moves no coordinate by more than ``tolerance``. Warm-started, a
  frame takes two or three steps.
* **Occlusion**: a marker whose position is not finite, or exactly ``(0, 0, 0)`` (what
  some exporters write for a missing marker), is left out of the frame.
* **Rank test**: before solving, on the seen markers' Jacobian ``J`` (unweighted, at the
  starting posture). A coordinate whose column moves the seen markers by less than
  ``min_sensitivity`` [m/rad] (``‖J_k‖``: no seen marker sits on what it moves, e.g. the
  elbow when no forearm marker is seen) is *held* at its previous value; the others must
  pass the test together, the smallest singular value of their columns reaching
  ``min_sensitivity``, or the whole frame is held. A held coordinate is never invented:
  the frame is flagged :attr:`IKFlag.HELD` and :attr:`IKFrame.held` says which.

Angles have the model's zero and sign (``docs/mocap.md`` maps them to ISB angles).
Two implementations compute the same steps: the plain one on Pinocchio
(:class:`~pinfollow.mocap.kinematics.MarkerKinematics`, any model), and a compiled one
(:mod:`pinfollow.mocap.compiled`, numba: models whose joints all have one coordinate),
taken when numba is installed; the tests hold them together.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import ConfigError, PinfollowError
from ..fast import kernels
from . import compiled
from .kinematics import MarkerKinematics
from .markerset import MarkerSet


class IKFlag(enum.IntFlag):
    """What happened in a frame: bits, ``0`` when every marker was seen and used.

    Attributes:
        OCCLUDED: Some markers of the set were not seen (left out of the frame).
        HELD: The seen markers do not determine some joints (rank test): those keep the
            previous frame's values (all of them when the rest fails the test too).
        NO_MARKERS: No marker was seen: every joint keeps its previous value (with
            ``HELD``).
        AT_LIMIT: A joint ended at one of its limits.
        NOT_CONVERGED: The solver stopped after ``max_iterations`` steps.
    """

    OCCLUDED = 1
    HELD = 2
    NO_MARKERS = 4
    AT_LIMIT = 8
    NOT_CONVERGED = 16


@dataclass(frozen=True)
class IKSettings:
    """Settings of :class:`MarkerIK`.

    Attributes:
        max_iterations: Steps per frame at most [1].
        first_iterations: Steps at most for the first frame (and after :meth:`MarkerIK.reset`),
            which starts from a posture that may be far from the markers [1].
        tolerance: A frame is solved when a step moves no coordinate by more than this
            [rad or m].
        min_sensitivity: The rank test's threshold [m/rad]: a coordinate whose Jacobian
            column is shorter is held, and the smallest singular value of the others'
            columns must reach it. 0.01 m/rad: a 0.5 mm marker error then moves the least
            determined combination of joints by at most 0.05 rad.
        damping: λ of the first step [1] (relative to ``diag A``).
    """

    max_iterations: int = 20
    first_iterations: int = 200
    tolerance: float = 1e-8
    min_sensitivity: float = 0.01
    damping: float = 1e-4

    def __post_init__(self) -> None:
        for name in ("max_iterations", "first_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise PinfollowError(
                    f"IKSettings.{name}: expected a positive integer, got {value!r}"
                )
        for name in ("tolerance", "min_sensitivity", "damping"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not (0 < value < math.inf)
            ):
                raise PinfollowError(
                    f"IKSettings.{name}: expected a positive number, got {value!r}"
                )


#: λ bounds of the Levenberg–Marquardt steps [1]: below, a step is Gauss–Newton's; above,
#: no step lowers the cost any more (the frame is at a minimum to rounding).
LAMBDA_MIN = 1e-12
LAMBDA_MAX = 1e8
#: Added to ``diag A`` in the damping term, so the step stays finite whatever ``A`` [m²/rad²].
DAMPING_FLOOR = 1e-12


@dataclass(frozen=True)
class IKFrame:
    """The solution of one frame.

    Attributes:
        q: The configuration (nq,) [rad or m], the model's zero and sign.
        errors: ``‖x_m(q) − x̂_m‖`` of each marker (M,) [m]; NaN for markers not seen.
        flags: What happened (:class:`IKFlag`).
        iterations: Steps taken [1].
        held: Which tangent coordinates kept their previous value (nv,), the rank test's
            verdict; all of them in a frame held whole.
    """

    q: np.ndarray
    errors: np.ndarray
    flags: IKFlag
    iterations: int
    held: np.ndarray

    @property
    def seen(self) -> np.ndarray:
        """Which markers were seen (M,)."""
        return ~np.isnan(self.errors)

    @property
    def used(self) -> np.ndarray:
        """Which markers the solution used (M,): those seen, none in a frame held whole."""
        return self.seen & (not self.held.all())

    @property
    def rms(self) -> float:
        """RMS of the seen markers' errors [m] (NaN when none was seen)."""
        return rms_of(self.errors)


def rms_of(errors: np.ndarray) -> float:
    """``√(mean e²)`` over the finite entries [m]; NaN when there are none."""
    finite = errors[~np.isnan(errors)]
    return float(np.sqrt(np.mean(finite**2))) if finite.size else math.nan


@dataclass(frozen=True)
class IKResult:
    """The solution of a whole trial, one row per frame.

    Attributes:
        t: Frame times (N,) [s].
        q: Configurations (N × nq) [rad or m].
        errors: Marker errors (N × M) [m], NaN for markers not seen.
        flags: :class:`IKFlag` bits per frame (N,).
        iterations: Steps per frame (N,).
        held: Tangent coordinates held per frame (N × nv).
        markers: The marker names (M).
    """

    t: np.ndarray
    q: np.ndarray
    errors: np.ndarray
    flags: np.ndarray
    iterations: np.ndarray
    held: np.ndarray
    markers: tuple[str, ...] = field(default=())

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def rms(self) -> np.ndarray:
        """RMS of the seen markers' errors per frame (N,) [m]."""
        e2 = np.where(np.isnan(self.errors), 0.0, self.errors**2)
        n = (~np.isnan(self.errors)).sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, np.sqrt(e2.sum(axis=1) / np.maximum(n, 1)), np.nan)

    @property
    def held_whole(self) -> np.ndarray:
        """Frames held whole: no coordinate solved (N,)."""
        return np.asarray(self.held.all(axis=1))

    def frame(self, k: int) -> IKFrame:
        """Frame ``k`` as an :class:`IKFrame`."""
        return IKFrame(
            self.q[k].copy(),
            self.errors[k].copy(),
            IKFlag(int(self.flags[k])),
            int(self.iterations[k]),
            self.held[k].copy(),
        )


def seen_markers(world: np.ndarray) -> np.ndarray:
    """Markers seen in a frame (…, M): finite, and not exactly ``(0, 0, 0)``."""
    return np.isfinite(world).all(axis=-1) & (world != 0.0).any(axis=-1)


def position_bounds(model: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The limits the IK keeps to: ``(index_q, index_v, lower, upper)``.

    Every joint with one configuration and one tangent coordinate (revolute, prismatic)
    is listed, with its limits (±inf where the model gives none); the coordinates of
    other joints (free-flyer, spherical, continuous) have no box.
    """
    idx_q, idx_v, lo, hi = [], [], [], []
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nq != 1 or joint.nv != 1:
            continue
        low = float(model.lowerPositionLimit[joint.idx_q])
        up = float(model.upperPositionLimit[joint.idx_q])
        idx_q.append(joint.idx_q)
        idx_v.append(joint.idx_v)
        lo.append(low if abs(low) < 1e300 else -math.inf)
        hi.append(up if abs(up) < 1e300 else math.inf)
    return (
        np.array(idx_q, dtype=np.intp),
        np.array(idx_v, dtype=np.intp),
        np.array(lo),
        np.array(hi),
    )


class MarkerIK:
    """Marker-based inverse kinematics on a Pinocchio model, frame by frame.

    Args:
        model: The Pinocchio model (locked joints already removed).
        markers: The marker set, every ``at`` known (:func:`~pinfollow.mocap.calibration.calibrate`).
        q0: The posture the first frame starts from (nq,) [rad or m]; default the
            model's neutral configuration. Clipped to the limits.
        settings: Solver settings (:class:`IKSettings`).
        fast: Take the compiled kernels (:mod:`pinfollow.mocap.compiled`): ``None``
            (default) when numba is installed, the model's joints all have one
            coordinate and the process-wide switch
            :func:`pinfollow.fast.kernels.use_compiled` is on (it is unless a program
            turns it off); ``False`` never; ``True`` always (raises when it cannot).

    Raises:
        UnknownFrameError: A marker sits on a frame the model does not have.
        ConfigError: A marker has no ``at``.
        PinfollowError: ``fast=True`` and the kernels cannot run this model.

    Example:
        >>> ik = MarkerIK(robot.model, markers, q0=q_start)
        >>> frame = ik.solve(positions)         # (M × 3) lab positions [m], NaN = not seen
        >>> frame.q, frame.rms, frame.flags
    """

    def __init__(
        self,
        model: pin.Model,
        markers: MarkerSet,
        *,
        q0: np.ndarray | None = None,
        settings: IKSettings | None = None,
        fast: bool | None = None,
    ):
        if markers.uncalibrated:
            raise ConfigError(
                f"marker(s) {', '.join(markers.uncalibrated)} have no `at`: give it, or "
                "calibrate it from a static trial",
                key="markers.set",
            )
        self.model = model
        self.markers = markers
        self.settings = settings or IKSettings()
        self.kinematics = MarkerKinematics(model, markers)
        self._weights = markers.weights
        self._bq, self._bv, self._lo, self._hi = position_bounds(model)
        self._R = np.asarray(markers.world.rotation).copy()
        self._p = np.asarray(markers.world.translation).copy()
        self._packed: tuple[np.ndarray, np.ndarray] | None = None
        if fast is True or (fast is None and kernels.compiled_wanted()):
            can = compiled.supported(model)
            if fast and not can:
                raise PinfollowError(
                    "the compiled marker IK takes models whose joints all have one coordinate "
                    "(revolute, prismatic); use fast=None or False for this model"
                )
            if can and compiled.load():
                self._packed = self._build_chain().pack()
            elif fast:
                raise PinfollowError(f"the compiled marker IK cannot run: {compiled.status()}")
        self._joint_of = np.zeros(model.nv, dtype=np.int64)
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            self._joint_of[jm.idx_v : jm.idx_v + jm.nv] = jid
        self._q = pin.neutral(model)
        self.reset(q0)

    def _build_chain(self) -> compiled.Chain:
        lower = np.full(self.model.nv, -math.inf)
        upper = np.full(self.model.nv, math.inf)
        lower[self._bv] = self._lo
        upper[self._bv] = self._hi
        s = self.settings
        return compiled.build_chain(
            self.model, self.kinematics.joints, self.kinematics.offsets, self._weights,
            self.kinematics.support, lower, upper, self.markers.world,
            (s.tolerance, s.min_sensitivity, s.damping),
        )  # fmt: skip

    @property
    def compiled(self) -> bool:
        """Whether frames are solved by the compiled kernels."""
        return self._packed is not None

    @property
    def q(self) -> np.ndarray:
        """The posture the next frame starts from (the last solution) (nq,)."""
        return self._q.copy()

    def reset(self, q0: np.ndarray | None = None) -> None:
        """Start again from ``q0`` (default: neutral), with the first frame's step budget."""
        q = pin.neutral(self.model) if q0 is None else np.array(q0, dtype=float).reshape(-1)
        if q.shape != (self.model.nq,) or not np.isfinite(q).all():
            raise PinfollowError(
                f"a starting posture needs {self.model.nq} finite numbers, got {q.tolist()}"
            )
        q[self._bq] = np.clip(q[self._bq], self._lo, self._hi)
        self._q = q
        self._limit = self.settings.first_iterations

    # -- one frame --------------------------------------------------------------------------

    def solve(self, positions: np.ndarray) -> IKFrame:
        """Solve one frame and start the next from its solution.

        Args:
            positions: Marker positions in the lab frame (M × 3) [m], in the set's order;
                a row that is not finite or is exactly zero is a marker not seen.

        Returns:
            The frame's solution; held coordinates keep their previous value.
        """
        lab = np.asarray(positions, dtype=float)
        if lab.shape != (self.kinematics.n, 3):
            raise PinfollowError(
                f"expected the positions of {self.kinematics.n} markers (M × 3), got shape {lab.shape}"
            )
        if self._packed is not None:
            q = self._q.copy()
            errors = np.empty(self.kinematics.n)
            held = np.zeros(self.model.nv, dtype=np.uint8)
            fbuf, ibuf = self._packed
            code = compiled.solve_frame(
                fbuf, ibuf, np.ascontiguousarray(lab), q, errors, held, self._limit
            )
            frame = IKFrame(q, errors, IKFlag(code >> 16), code & 0xFFFF, held.astype(bool))
        else:
            frame = self._solve_plain(lab, self._q, self._limit)
        self._q = frame.q.copy()
        # a frame after held coordinates may start far from the markers: a larger budget
        held_any = bool(frame.held.any())
        self._limit = self.settings.first_iterations if held_any else self.settings.max_iterations
        return frame

    def _solve_plain(self, lab: np.ndarray, q_start: np.ndarray, limit: int) -> IKFrame:
        """The Levenberg–Marquardt steps of one frame on Pinocchio (module docstring)."""
        kin, model, s = self.kinematics, self.model, self.settings
        n = kin.n
        X = lab @ self._R.T + self._p
        seen = seen_markers(lab)
        flags = IKFlag(0) if seen.all() else IKFlag.OCCLUDED
        errors = np.full(n, math.nan)
        q = q_start.copy()
        all_held = np.ones(model.nv, dtype=bool)
        if not seen.any():
            return IKFrame(q, errors, flags | IKFlag.NO_MARKERS | IKFlag.HELD, 0, all_held)
        X = np.where(seen[:, None], X, 0.0)
        sw = np.sqrt(self._weights * seen)
        P, J = kin.evaluate_flat(q)
        rows = J.reshape(3 * n, -1)
        seen_rows = rows[np.repeat(seen, 3)]
        A0 = seen_rows.T @ seen_rows
        held = np.diag(A0) < s.min_sensitivity**2
        keep = ~held
        if not keep.any() or np.linalg.eigvalsh(A0[np.ix_(keep, keep)])[0] < s.min_sensitivity**2:
            errors[seen] = np.linalg.norm(P - X, axis=1)[seen]
            return IKFrame(q, errors, flags | IKFlag.HELD, 0, all_held)
        if held.any():
            flags |= IKFlag.HELD
        sw3 = np.repeat(sw, 3)
        r = (P - X).reshape(-1) * sw3
        Jw = rows * sw3[:, None]
        cost = float(r @ r)
        lam = s.damping
        bq, bv, lo, hi = self._bq, self._bv, self._lo, self._hi
        converged = False
        iterations = 0
        while iterations < limit:
            iterations += 1
            A = Jw.T @ Jw
            g = Jw.T @ r
            qb, gb = q[bq], g[bv]
            blocked = held.copy()
            blocked[bv] |= ((qb <= lo) & (gb > 0)) | ((qb >= hi) & (gb < 0))
            free = ~blocked
            if not free.any():
                converged = True
                break
            H = A[np.ix_(free, free)]
            H[np.diag_indices_from(H)] += lam * (np.diag(H) + DAMPING_FLOOR)
            try:
                step = np.zeros(model.nv)
                step[free] = np.linalg.solve(H, -g[free])
            except np.linalg.LinAlgError:
                lam *= 10.0
                if lam > LAMBDA_MAX:
                    converged = True
                    break
                continue
            q_new = pin.integrate(model, q, step)
            q_new[bq] = np.clip(q_new[bq], lo, hi)
            moved = float(np.max(np.abs(pin.difference(model, q, q_new)), initial=0.0))
            P_new, J_new = kin.evaluate_flat(q_new)
            r_new = (P_new - X).reshape(-1) * sw3
            cost_new = float(r_new @ r_new)
            if cost_new <= cost:
                q, P, r, cost = q_new, P_new, r_new, cost_new
                Jw = J_new.reshape(3 * n, -1) * sw3[:, None]
                lam = max(lam * 0.1, LAMBDA_MIN)
                if moved <= s.tolerance:
                    converged = True
                    break
            else:
                lam *= 10.0
                if lam > LAMBDA_MAX or moved <= s.tolerance:
                    converged = True
                    break
        if not converged:
            flags |= IKFlag.NOT_CONVERGED
        if np.any((q[bq] <= lo) | (q[bq] >= hi)):
            flags |= IKFlag.AT_LIMIT
        errors[seen] = np.linalg.norm(P - X, axis=1)[seen]
        return IKFrame(q, errors, flags, iterations, held)

    # -- a trial ----------------------------------------------------------------------------

    def solve_trial(self, positions: np.ndarray, t: np.ndarray | None = None) -> IKResult:
        """Solve every frame of a trial in order, each warm-started from the last solved.

        Args:
            positions: Lab positions (N × M × 3) [m], NaN or exact zeros for markers not seen.
            t: Frame times (N,) [s]; default ``0, 1, 2, ...``.

        Returns:
            One row per frame; the solver then starts from the last frame's posture.
        """
        lab = np.ascontiguousarray(positions, dtype=float)
        n_frames = lab.shape[0] if lab.ndim == 3 else -1
        if lab.ndim != 3 or lab.shape[1:] != (self.kinematics.n, 3):
            raise PinfollowError(
                f"expected positions of {self.kinematics.n} markers per frame (N × M × 3), "
                f"got shape {lab.shape}"
            )
        times = np.arange(n_frames, dtype=float) if t is None else np.asarray(t, dtype=float)
        Q = np.empty((n_frames, self.model.nq))
        E = np.empty((n_frames, self.kinematics.n))
        H = np.zeros((n_frames, self.model.nv), dtype=np.uint8)
        codes = np.zeros(n_frames, dtype=np.int64)
        if self._packed is not None:
            fbuf, ibuf = self._packed
            s = self.settings
            compiled.solve_trial(
                fbuf, ibuf, lab, self._q, Q, E, H, codes, self._limit, s.max_iterations,
                s.first_iterations,
            )  # fmt: skip
            if n_frames:
                self._q = Q[-1].copy()
                self._limit = s.first_iterations if H[-1].any() else s.max_iterations
        else:
            for k in range(n_frames):
                frame = self.solve(lab[k])
                Q[k], E[k], H[k] = frame.q, frame.errors, frame.held
                codes[k] = (int(frame.flags) << 16) | frame.iterations
        return IKResult(
            times, Q, E, codes >> 16, codes & 0xFFFF, H.astype(bool), self.markers.names
        )

    # -- what the markers determine -----------------------------------------------------------

    def sensitivity(self, q: np.ndarray | None = None, seen: np.ndarray | None = None) -> float:
        """Smallest singular value of the seen markers' Jacobian at ``q`` [m/rad].

        The rank test's quantity: how far the seen markers move, at least, when the
        joints move by a unit tangent vector. Default: every marker, the current posture.
        """
        q = self._q if q is None else np.asarray(q, dtype=float)
        _, J = self.kinematics.evaluate_flat(q)
        rows = J.reshape(3 * self.kinematics.n, -1)
        if seen is not None:
            rows = rows[np.repeat(np.asarray(seen, dtype=bool), 3)]
        if rows.shape[0] == 0:
            return 0.0
        return float(np.sqrt(max(np.linalg.eigvalsh(rows.T @ rows)[0], 0.0)))

    def undetermined(self, q: np.ndarray | None = None) -> list[str]:
        """The joints the whole set leaves undetermined at ``q`` (empty when it passes).

        The joints that take part in the least determined direction (the eigenvector of
        ``JᵀJ`` of the smallest eigenvalue), when that direction fails the rank test.
        """
        q = self._q if q is None else np.asarray(q, dtype=float)
        _, J = self.kinematics.evaluate_flat(q)
        rows = J.reshape(3 * self.kinematics.n, -1)
        values, vectors = np.linalg.eigh(rows.T @ rows)
        out: list[str] = []
        for value, vector in zip(values, vectors.T, strict=True):
            if value >= self.settings.min_sensitivity**2:
                break
            for k in np.flatnonzero(np.abs(vector) > 0.3):
                name = str(self.model.names[int(self._joint_of[k])])
                if name not in out:
                    out.append(name)
        return out
