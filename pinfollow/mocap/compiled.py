"""The marker IK compiled with numba: the steps of :mod:`pinfollow.mocap.ik` in one call.

For models whose joints all have one coordinate (revolute, prismatic, about any axis),
the forward kinematics is a product of a few 3 × 3 rotations, so a whole frame — the
kinematics, the markers' Jacobian, the rank test, the Levenberg–Marquardt steps with their
box limits — fits in a compiled function that costs a few microseconds, where the plain
path spends most of its time in the per-call cost of Pinocchio and NumPy. The arithmetic
is the plain path's (:meth:`pinfollow.mocap.ik.MarkerIK.solve`); ``tests/mocap`` holds
the two together.

The model is described by a :class:`Chain` (built from Pinocchio's model once):

* joint ``j`` (1 … nj; 0 is the universe): its parent, its kind (0 revolute, 1
  prismatic), its placement in the parent ``(R, t)`` and its unit axis in its own frame;
  ``oR_j = oR_p R_j Rot(a_j, q_j)``, ``op_j = op_p + oR_p t_j`` (revolute), and for a
  prismatic joint ``oR_j = oR_p R_j``, ``op_j = op_p + oR_p (t_j + R_j a_j q_j)``;
* marker m: its joint, its position ``c_m`` in the joint's frame, its weight, and the
  coordinates that move it. Its Jacobian column for coordinate k of joint ``j_k`` is
  ``a_k × (x_m − op_k)`` (revolute) or ``a_k`` (prismatic), ``a_k = oR_k a_j`` in the world.

Importing this module imports NumPy only; :func:`load` imports numba and compiles the
kernels (or reads them from numba's cache) on first use. ``PINFOLLOW_NO_JIT=1`` keeps
them off.
"""

from __future__ import annotations

import importlib.util
import math
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

#: numba is installed and ``PINFOLLOW_NO_JIT`` is not set.
AVAILABLE = not os.environ.get("PINFOLLOW_NO_JIT") and importlib.util.find_spec("numba") is not None

REVOLUTE = 0
PRISMATIC = 1
#: Pinocchio's one-coordinate joints, by ``shortname()``: kind and axis in the joint frame.
_AXES = {
    "JointModelRX": (REVOLUTE, (1.0, 0.0, 0.0)),
    "JointModelRY": (REVOLUTE, (0.0, 1.0, 0.0)),
    "JointModelRZ": (REVOLUTE, (0.0, 0.0, 1.0)),
    "JointModelPX": (PRISMATIC, (1.0, 0.0, 0.0)),
    "JointModelPY": (PRISMATIC, (0.0, 1.0, 0.0)),
    "JointModelPZ": (PRISMATIC, (0.0, 0.0, 1.0)),
}
_UNALIGNED = {"JointModelRevoluteUnaligned": REVOLUTE, "JointModelPrismaticUnaligned": PRISMATIC}

#: Frame outcome codes written by the kernels (the bits of :class:`pinfollow.mocap.ik.IKFlag`).
OCCLUDED = 1
HELD = 2
NO_MARKERS = 4
AT_LIMIT = 8
NOT_CONVERGED = 16
#: λ bounds and the damping floor (as :mod:`pinfollow.mocap.ik`).
LAMBDA_MIN = 1e-12
LAMBDA_MAX = 1e8
DAMPING_FLOOR = 1e-12


def joint_kind(joint: Any) -> tuple[int, np.ndarray] | None:
    """``(kind, unit axis)`` of a one-coordinate joint the kernels know, else ``None``."""
    name = joint.shortname()
    if name in _AXES:
        kind, unit = _AXES[name]
        return kind, np.array(unit)
    if name in _UNALIGNED:
        axis = np.array(joint.extract().axis, dtype=float)
        return _UNALIGNED[name], axis / float(np.linalg.norm(axis))
    return None


def supported(model: pin.Model) -> bool:
    """Whether every joint of ``model`` has one coordinate of a kind the kernels know."""
    return all(joint_kind(model.joints[j]) is not None for j in range(1, model.njoints))


@dataclass(frozen=True)
class Chain:
    """The arrays the kernels read: the model's joints and the markers on them.

    Attributes:
        parents: Parent of each joint (nj + 1,), the universe first.
        kinds: ``REVOLUTE`` or ``PRISMATIC`` (nj + 1,).
        index: Each joint's coordinate (nj + 1,).
        rotations: Joint placements in the parent, rotation (nj + 1, 3, 3).
        translations: ... and translation (nj + 1, 3) [m].
        axes: Unit axis in the joint's frame (nj + 1, 3).
        marker_joint: Each marker's joint (M,).
        offsets: Each marker in its joint's frame (M, 3) [m].
        weights: ``w_m`` (M,).
        support: 1 where coordinate k moves marker m (M, nv).
        lower: Lower limits (nv,) (−inf: none).
        upper: Upper limits (nv,) (+inf: none).
        world: Lab frame in the world: rotation rows then translation (4, 3).
        settings: ``tolerance, min_sensitivity², damping`` (3,).
        joint_of: The joint of each coordinate (nv,).
    """

    parents: np.ndarray
    kinds: np.ndarray
    index: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray
    axes: np.ndarray
    marker_joint: np.ndarray
    offsets: np.ndarray
    weights: np.ndarray
    support: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    world: np.ndarray
    settings: np.ndarray
    joint_of: np.ndarray

    def pack(self) -> tuple[np.ndarray, np.ndarray]:
        """The arrays packed into one float and one int buffer (:func:`unpack` reads them).

        numba's call cost grows with the number of arguments: two buffers keep a frame's
        call to a few arguments.
        """
        n, M, nv = self.parents.size, self.marker_joint.size, self.lower.size
        ibuf = np.concatenate(
            [[n, M, nv], self.parents, self.kinds, self.index, self.marker_joint,
             self.support.reshape(-1), self.joint_of]
        ).astype(np.int64)  # fmt: skip
        fbuf = np.concatenate(
            [self.rotations.reshape(-1), self.translations.reshape(-1), self.axes.reshape(-1),
             self.offsets.reshape(-1), self.weights, self.lower, self.upper,
             self.world.reshape(-1), self.settings]
        ).astype(float)  # fmt: skip
        return fbuf, ibuf


def build_chain(
    model: pin.Model,
    marker_joints: np.ndarray,
    offsets: np.ndarray,
    weights: np.ndarray,
    support: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    world: pin.SE3,
    settings: tuple[float, float, float],
) -> Chain:
    """The :class:`Chain` of a model whose joints the kernels know (:func:`supported`).

    Args:
        model: The Pinocchio model.
        marker_joints: Each marker's parent joint (M,).
        offsets: Each marker in its joint's frame (M × 3) [m].
        weights: ``w_m`` (M,).
        support: ``S[m, k]`` (M × nv).
        lower: Lower limit of each coordinate (nv,).
        upper: Upper limit of each coordinate (nv,).
        world: Placement of the lab frame in the world.
        settings: ``(tolerance, min_sensitivity, damping)``.
    """
    n = model.njoints
    parents = np.zeros(n, dtype=np.int64)
    kinds = np.zeros(n, dtype=np.int64)
    index = np.zeros(n, dtype=np.int64)
    rotations = np.zeros((n, 3, 3))
    rotations[0] = np.eye(3)
    translations = np.zeros((n, 3))
    axes = np.zeros((n, 3))
    for j in range(1, n):
        joint = model.joints[j]
        known = joint_kind(joint)
        if known is None:
            raise ValueError(
                f"joint {model.names[j]} ({joint.shortname()}) is not one the kernels know"
            )
        kinds[j], axes[j] = known
        parents[j] = model.parents[j]
        index[j] = joint.idx_q
        rotations[j] = model.jointPlacements[j].rotation
        translations[j] = model.jointPlacements[j].translation
    joint_of = np.zeros(model.nv, dtype=np.int64)
    for j in range(1, n):
        joint_of[model.joints[j].idx_v] = j
    w = np.zeros((4, 3))
    w[:3] = world.rotation
    w[3] = world.translation
    tolerance, min_sensitivity, damping = settings
    return Chain(
        parents, kinds, index, rotations, translations, axes,
        np.asarray(marker_joints, dtype=np.int64), np.ascontiguousarray(offsets, dtype=float),
        np.ascontiguousarray(weights, dtype=float), np.ascontiguousarray(support, dtype=np.uint8),
        np.ascontiguousarray(lower, dtype=float), np.ascontiguousarray(upper, dtype=float), w,
        np.array([tolerance, min_sensitivity**2, damping]), joint_of,
    )  # fmt: skip


# -- the kernels: plain functions until load() compiles them ---------------------------------

_PLAIN: dict[str, Callable[..., Any]] = {}


def _kernel(fn: Callable[..., Any]) -> Callable[..., Any]:
    _PLAIN[fn.__name__] = fn
    return fn


@_kernel
def unpack(fbuf, ibuf):  # noqa: D103
    # the arrays of Chain.pack(), as views of the two buffers
    n, M, nv = ibuf[0], ibuf[1], ibuf[2]
    i = 3
    parents = ibuf[i : i + n]
    i += n
    kinds = ibuf[i : i + n]
    i += n
    index = ibuf[i : i + n]
    i += n
    marker_joint = ibuf[i : i + M]
    i += M
    support = ibuf[i : i + M * nv].reshape((M, nv))
    i += M * nv
    joint_of = ibuf[i : i + nv]
    f = 0
    rotations = fbuf[f : f + 9 * n].reshape((n, 3, 3))
    f += 9 * n
    translations = fbuf[f : f + 3 * n].reshape((n, 3))
    f += 3 * n
    axes = fbuf[f : f + 3 * n].reshape((n, 3))
    f += 3 * n
    offsets = fbuf[f : f + 3 * M].reshape((M, 3))
    f += 3 * M
    weights = fbuf[f : f + M]
    f += M
    lower = fbuf[f : f + nv]
    f += nv
    upper = fbuf[f : f + nv]
    f += nv
    world = fbuf[f : f + 12].reshape((4, 3))
    f += 12
    settings = fbuf[f : f + 3]
    return (
        parents, kinds, index, rotations, translations, axes, marker_joint, offsets, weights,
        support, lower, upper, world, settings, joint_of,
    )  # fmt: skip


@_kernel
def forward(parents, kinds, index, rotations, translations, axes, q, oR, op, oa):  # noqa: D103
    # oR, op, oa: world rotation, origin and axis of every joint (universe: identity)
    for i in range(3):
        for k in range(3):
            oR[0, i, k] = 1.0 if i == k else 0.0
        op[0, i] = 0.0
        oa[0, i] = 0.0
    local = np.empty((3, 3))
    for j in range(1, parents.size):
        p = parents[j]
        theta = q[index[j]]
        ax, ay, az = axes[j, 0], axes[j, 1], axes[j, 2]
        # base = oR_p R_j ; origin = op_p + oR_p t_j
        for i in range(3):
            for k in range(3):
                acc = 0.0
                for s in range(3):
                    acc += oR[p, i, s] * rotations[j, s, k]
                local[i, k] = acc
            acc = op[p, i]
            for s in range(3):
                acc += oR[p, i, s] * translations[j, s]
            op[j, i] = acc
        for i in range(3):
            oa[j, i] = local[i, 0] * ax + local[i, 1] * ay + local[i, 2] * az
        if kinds[j] == 0:  # revolute: Rot(a, θ) = I + sin θ [a]× + (1 − cos θ) [a]×²
            s_, c_ = math.sin(theta), 1.0 - math.cos(theta)
            r00 = 1.0 - c_ * (ay * ay + az * az)
            r11 = 1.0 - c_ * (ax * ax + az * az)
            r22 = 1.0 - c_ * (ax * ax + ay * ay)
            r01 = c_ * ax * ay - s_ * az
            r10 = c_ * ax * ay + s_ * az
            r02 = c_ * ax * az + s_ * ay
            r20 = c_ * ax * az - s_ * ay
            r12 = c_ * ay * az - s_ * ax
            r21 = c_ * ay * az + s_ * ax
            for i in range(3):
                l0, l1, l2 = local[i, 0], local[i, 1], local[i, 2]
                oR[j, i, 0] = l0 * r00 + l1 * r10 + l2 * r20
                oR[j, i, 1] = l0 * r01 + l1 * r11 + l2 * r21
                oR[j, i, 2] = l0 * r02 + l1 * r12 + l2 * r22
        else:  # prismatic: the origin slides along the world axis
            for i in range(3):
                for k in range(3):
                    oR[j, i, k] = local[i, k]
                op[j, i] += oa[j, i] * theta


@_kernel
def markers_and_jacobian(  # noqa: D103
    kinds, index, marker_joint, offsets, support, oR, op, oa, joint_of, P, J
):
    # P (M × 3) world positions; J (3M × nv) Jacobian rows
    M = marker_joint.size
    nv = J.shape[1]
    for m in range(M):
        jm = marker_joint[m]
        for i in range(3):
            P[m, i] = (
                op[jm, i]
                + oR[jm, i, 0] * offsets[m, 0]
                + oR[jm, i, 1] * offsets[m, 1]
                + oR[jm, i, 2] * offsets[m, 2]
            )
        for k in range(nv):
            r = 3 * m
            if support[m, k] == 0:
                J[r, k] = 0.0
                J[r + 1, k] = 0.0
                J[r + 2, k] = 0.0
                continue
            jk = joint_of[k]
            if kinds[jk] == 0:
                dx = P[m, 0] - op[jk, 0]
                dy = P[m, 1] - op[jk, 1]
                dz = P[m, 2] - op[jk, 2]
                J[r, k] = oa[jk, 1] * dz - oa[jk, 2] * dy
                J[r + 1, k] = oa[jk, 2] * dx - oa[jk, 0] * dz
                J[r + 2, k] = oa[jk, 0] * dy - oa[jk, 1] * dx
            else:
                J[r, k] = oa[jk, 0]
                J[r + 1, k] = oa[jk, 1]
                J[r + 2, k] = oa[jk, 2]


@_kernel
def cholesky_solve(H, b, n, L, x):  # noqa: D103
    # solve H[:n, :n] x = b[:n] (SPD) into x; False when H is not positive definite
    for i in range(n):
        for k in range(i + 1):
            acc = H[i, k]
            for s in range(k):
                acc -= L[i, s] * L[k, s]
            if i == k:
                if not acc > 0.0:
                    return False
                L[i, i] = math.sqrt(acc)
            else:
                L[i, k] = acc / L[k, k]
    for i in range(n):
        acc = b[i]
        for s in range(i):
            acc -= L[i, s] * x[s]
        x[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for s in range(i + 1, n):
            acc -= L[s, i] * x[s]
        x[i] = acc / L[i, i]
    return True


@_kernel
def cost_of(P, X, seen, weights):  # noqa: D103
    acc = 0.0
    for m in range(P.shape[0]):
        if seen[m]:
            for i in range(3):
                d = P[m, i] - X[m, i]
                acc += weights[m] * d * d
    return acc


@_kernel
def solve_frame(fbuf, ibuf, lab, q, errors, held, max_iterations):  # noqa: D103
    # One frame: lab (M × 3) lab positions; q (nq) warm start, overwritten by the solution;
    # errors (M) and held (nv: 1 = coordinate held) written; returns flags * 2**16 + iterations.
    (
        parents, kinds, index, rotations, translations, axes, marker_joint, offsets, weights,
        support, lower, upper, world, settings, joint_of,
    ) = unpack(fbuf, ibuf)  # fmt: skip
    M = marker_joint.size
    nv = q.size
    nj = parents.size
    tolerance, min_s2, damping = settings[0], settings[1], settings[2]
    X = np.empty((M, 3))
    seen = np.zeros(M, dtype=np.bool_)
    n_seen = 0
    for m in range(M):
        finite = True
        nonzero = False
        for i in range(3):
            v = lab[m, i]
            if not math.isfinite(v):
                finite = False
            if v != 0.0:
                nonzero = True
        if finite and nonzero:
            seen[m] = True
            n_seen += 1
            for i in range(3):
                X[m, i] = (
                    world[3, i]
                    + world[i, 0] * lab[m, 0]
                    + world[i, 1] * lab[m, 1]
                    + world[i, 2] * lab[m, 2]
                )
        else:
            for i in range(3):
                X[m, i] = 0.0
    flags = 0
    if n_seen < M:
        flags |= OCCLUDED
    for m in range(M):
        errors[m] = math.nan
    if n_seen == 0:
        for k in range(nv):
            held[k] = 1
        return (flags | NO_MARKERS | HELD) * 65536
    oR = np.empty((nj, 3, 3))
    op = np.empty((nj, 3))
    oa = np.empty((nj, 3))
    P = np.empty((M, 3))
    J = np.empty((3 * M, nv))
    forward(parents, kinds, index, rotations, translations, axes, q, oR, op, oa)
    markers_and_jacobian(kinds, index, marker_joint, offsets, support, oR, op, oa, joint_of, P, J)
    A = np.zeros((nv, nv))
    L = np.empty((nv, nv))
    x = np.empty(nv)
    b = np.empty(nv)
    # the rank test on A0 = Σ_seen J_mᵀ J_m (unweighted): a coordinate that moves no seen
    # marker by min_sensitivity per unit is held; the others must pass A0_ff − s² I ≻ 0
    # (Cholesky), else the whole frame is held
    for a in range(nv):
        for c in range(a + 1):
            acc = 0.0
            for m in range(M):
                if seen[m]:
                    r = 3 * m
                    acc += J[r, a] * J[r, c] + J[r + 1, a] * J[r + 1, c] + J[r + 2, a] * J[r + 2, c]
            A[a, c] = acc
            A[c, a] = acc
    free = np.empty(nv, dtype=np.int64)
    Hf = np.empty((nv, nv))
    n_free = 0
    for k in range(nv):
        if A[k, k] < min_s2:
            held[k] = 1
        else:
            held[k] = 0
            free[n_free] = k
            n_free += 1
    whole = n_free == 0
    if not whole:
        for a in range(n_free):
            for c in range(n_free):
                Hf[a, c] = A[free[a], free[c]]
            Hf[a, a] -= min_s2
            b[a] = 0.0
        whole = not cholesky_solve(Hf, b, n_free, L, x)
    if whole:
        for k in range(nv):
            held[k] = 1
        for m in range(M):
            if seen[m]:
                errors[m] = math.sqrt(
                    (P[m, 0] - X[m, 0]) ** 2 + (P[m, 1] - X[m, 1]) ** 2 + (P[m, 2] - X[m, 2]) ** 2
                )
        return (flags | HELD) * 65536
    if n_free < nv:
        flags |= HELD
    cost = cost_of(P, X, seen, weights)
    lam = damping
    g = np.empty(nv)
    q_new = np.empty(nv)
    P_new = np.empty((M, 3))
    J_new = np.empty((3 * M, nv))
    iterations = 0
    converged = False
    while iterations < max_iterations:
        iterations += 1
        # A = Jᵀ W J, g = Jᵀ W (x − x̂) over the seen markers
        for a in range(nv):
            acc_g = 0.0
            for m in range(M):
                if seen[m]:
                    r = 3 * m
                    acc_g += weights[m] * (
                        J[r, a] * (P[m, 0] - X[m, 0])
                        + J[r + 1, a] * (P[m, 1] - X[m, 1])
                        + J[r + 2, a] * (P[m, 2] - X[m, 2])
                    )
            g[a] = acc_g
            for c in range(a + 1):
                acc = 0.0
                for m in range(M):
                    if seen[m]:
                        r = 3 * m
                        acc += weights[m] * (
                            J[r, a] * J[r, c]
                            + J[r + 1, a] * J[r + 1, c]
                            + J[r + 2, a] * J[r + 2, c]
                        )
                A[a, c] = acc
                A[c, a] = acc
        nf = 0
        for k in range(nv):
            blocked = (
                held[k] == 1
                or (q[k] <= lower[k] and g[k] > 0.0)
                or (q[k] >= upper[k] and g[k] < 0.0)
            )
            if not blocked:
                free[nf] = k
                nf += 1
        for a in range(nf):
            for c in range(nf):
                Hf[a, c] = A[free[a], free[c]]
            Hf[a, a] += lam * (A[free[a], free[a]] + DAMPING_FLOOR)
            b[a] = -g[free[a]]
        if nf == 0:  # every coordinate held at a limit by its gradient: a minimum
            converged = True
            break
        if not cholesky_solve(Hf, b, nf, L, x):
            lam *= 10.0
            if lam > LAMBDA_MAX:
                converged = True
                break
            continue
        step = 0.0
        for k in range(nv):
            q_new[k] = q[k]
        for a in range(nf):
            k = free[a]
            v = q[k] + x[a]
            if v < lower[k]:
                v = lower[k]
            elif v > upper[k]:
                v = upper[k]
            q_new[k] = v
            d = abs(v - q[k])
            if d > step:
                step = d
        forward(parents, kinds, index, rotations, translations, axes, q_new, oR, op, oa)
        markers_and_jacobian(
            kinds, index, marker_joint, offsets, support, oR, op, oa, joint_of, P_new, J_new
        )
        cost_new = cost_of(P_new, X, seen, weights)
        if cost_new <= cost:
            for k in range(nv):
                q[k] = q_new[k]
            P, P_new = P_new, P
            J, J_new = J_new, J
            cost = cost_new
            lam = max(lam * 0.1, LAMBDA_MIN)
            if step <= tolerance:
                converged = True
                break
        else:
            lam *= 10.0
            if lam > LAMBDA_MAX or step <= tolerance:
                converged = True
                break
    if not converged:
        flags |= NOT_CONVERGED
    for k in range(nv):
        if q[k] <= lower[k] or q[k] >= upper[k]:
            flags |= AT_LIMIT
            break
    for m in range(M):
        if seen[m]:
            errors[m] = math.sqrt(
                (P[m, 0] - X[m, 0]) ** 2 + (P[m, 1] - X[m, 1]) ** 2 + (P[m, 2] - X[m, 2]) ** 2
            )
    return flags * 65536 + iterations


@_kernel
def solve_trial(fbuf, ibuf, lab, q0, Q, E, H, codes, limit0, max_iterations, first):  # noqa: D103
    # every frame of lab (N × M × 3), each warm-started from the last; Q (N × nq), E (N × M),
    # H (N × nv) and codes (N) written. The first frame gets limit0 steps at most, a frame
    # after one with held coordinates `first` (its start may be far from the markers).
    q = q0.copy()
    limit = limit0
    for n in range(lab.shape[0]):
        codes[n] = solve_frame(fbuf, ibuf, lab[n], q, E[n], H[n], limit)
        Q[n] = q
        limit = max_iterations
        for k in range(q.size):
            if H[n, k]:
                limit = first
                break
    return 0


_lock = threading.Lock()
_loaded: bool | None = None
_how = "not loaded"


def load() -> bool:
    """Compile the kernels once per process (or read them from numba's cache).

    Returns:
        ``True`` when compiled; ``False`` without numba or with ``PINFOLLOW_NO_JIT`` set.
    """
    global _loaded, _how
    if _loaded is not None:
        return _loaded
    with _lock:
        if _loaded is not None:
            return _loaded
        if not AVAILABLE:
            _loaded = False
            _how = "plain (numba is not installed, or PINFOLLOW_NO_JIT is set)"
            return False
        try:
            import numba
        except Exception as exc:  # noqa: BLE001 (a broken numba install: the plain path runs)
            _loaded = False
            _how = f"plain (numba cannot be imported: {type(exc).__name__}: {exc})"
            return False
        try:
            compiled = {name: numba.njit(cache=True)(fn) for name, fn in _PLAIN.items()}
            _how = f"compiled (numba {numba.__version__})"
        except RuntimeError:  # "cannot cache function ...: no locator available"
            compiled = {name: numba.njit(cache=False)(fn) for name, fn in _PLAIN.items()}
            _how = f"compiled (numba {numba.__version__}, in memory)"
        # the kernels call each other through this module's globals
        globals().update(compiled)
        _loaded = True
        return True


def status() -> str:
    """How the kernels run in this process."""
    return _how
