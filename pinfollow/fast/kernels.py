"""Compiled kernels of the hot path (optional: used when numba is installed).

The follower's tick is a handful of operations on arrays of at most 3 × n entries, where
NumPy's per-call overhead dominates. These kernels do the same arithmetic as the NumPy
reference code of :mod:`pinfollow.law.inverse` and :mod:`pinfollow.followers` in one compiled call:

* :func:`solve_task` — eq. 4 with diagonal positive weights, ``q̇ = q̂̇ + W⁻¹Jᵀ y``,
  ``(JW⁻¹Jᵀ + λ²I) y = v − J q̂̇`` (λ² from :class:`~pinfollow.law.inverse.Damping`);
* :func:`intent_filter_step` — eq. 6 lines 2–3 of one tick: the estimate update, the
  posture velocity and :func:`solve_task`, keeping the follower's rows;
* :func:`guard_measure`, :func:`guard_command` and :func:`guarded_intent_step` — the
  common tick of the safety stage :class:`~pinfollow.control.guard.Guard` (measurement checks,
  conditioning, ẋ speed bound, limit bounds), alone or around the intent filter's tick.

A kernel takes its arrays packed into one float and one int buffer (numba's dispatch cost
grows with the number of arguments). Where each field lies is written once, in a
:class:`Layout` of named fields built with the plan (:func:`tick_layout`,
:func:`guard_layout`): the int buffer's header holds every array field's start, so the
kernels read ``fbuf[ibuf[I_INV_W] : ...]`` and no offset is computed by hand.

**When the kernels are compiled** (the JIT policy, ``docs/performance.md``). Importing this
module imports nothing but NumPy: the kernels are plain functions until the first agent
asks for its compiled tick (:func:`enabled`), which imports numba and compiles them (or
loads them from numba's on-disk cache). Whether agents ask is one process-wide switch,
:func:`use_compiled`: on by default (a sweep, an experiment, a real-time loop — anything
that runs many ticks), turned off by ``pinfollow run``, ``check`` and ``view`` (one run of
a few thousand steps is faster without the kernels than numba's import and cache load, and
much faster than a first compile). ``PINFOLLOW_NO_JIT=1`` turns the kernels off for the
whole process. Where numba has no writable cache folder (a read-only installation and no
writable home, as in many containers), the kernels are compiled in memory instead.

The NumPy code is the reference; ``tests/fast/test_kernels.py`` (``tests/control/test_guard_fast.py``
for the guard) checks that both give the same numbers to 1e-12.

This module depends on NumPy (and numba) only: its callers hand it plain arrays.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import threading
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

#: numba is installed and ``PINFOLLOW_NO_JIT`` is not set: the kernels can be compiled.
#: (Found without importing numba, which only :func:`enabled` does.)
AVAILABLE = not os.environ.get("PINFOLLOW_NO_JIT") and importlib.util.find_spec("numba") is not None

_F = TypeVar("_F", bound=Callable[..., Any])
#: The kernels by name, as plain Python functions (compiled by :func:`load`).
_PLAIN: dict[str, Callable[..., Any]] = {}
_lock = threading.Lock()
#: Process-wide switch of :func:`use_compiled`.
_wanted = True
#: ``None`` before :func:`load`; then whether the kernels are compiled.
_loaded: bool | None = None
#: What :func:`load` found (for :func:`status`).
_how = "not loaded"


def kernel(fn: _F) -> _F:
    """Mark ``fn`` as a kernel: compiled by :func:`load`, a plain function until then."""
    _PLAIN[fn.__name__] = fn
    return fn


def use_compiled(flag: bool) -> bool:
    """Switch the compiled kernels on or off for agents built from now on, in this process.

    Agents built with ``fast=None`` (the default) follow this switch; ``fast=True`` asks for
    the kernels anyway. ``pinfollow run``, ``check`` and ``view`` switch it off (a single
    run runs without the kernels); sweeps, experiments and the Python API leave it on.

    Returns:
        The switch as it was (to put it back).
    """
    global _wanted
    previous, _wanted = _wanted, bool(flag)
    return previous


def compiled_wanted() -> bool:
    """The switch of :func:`use_compiled` (whether numba is installed or not)."""
    return _wanted


def enabled() -> bool:
    """Whether agents built now (``fast=None``) take the compiled path; loads the kernels."""
    return _wanted and load()


def load() -> bool:
    """Compile the kernels (import numba, wrap each kernel), once per process.

    Each kernel is compiled on its first call, or read from numba's on-disk cache. Where
    numba finds no writable cache folder (it raises "cannot cache function ...: no locator
    available" for a read-only installation without a writable home or
    ``NUMBA_CACHE_DIR``), the kernels are compiled without the cache, in memory.

    Returns:
        ``True`` when the kernels are compiled; ``False`` without numba, with
        ``PINFOLLOW_NO_JIT`` set, or when numba cannot be imported (the NumPy reference then
        runs; :func:`status` says why).
    """
    global _loaded, _how
    if _loaded is not None:
        return _loaded
    with _lock:
        if _loaded is not None:
            return _loaded
        if not AVAILABLE:
            _loaded = False
            _how = (
                "plain NumPy (PINFOLLOW_NO_JIT is set)"
                if os.environ.get("PINFOLLOW_NO_JIT")
                else 'plain NumPy (numba is not installed: pip install "pinfollow[fast]")'
            )
            return False
        try:
            import numba
        except Exception as exc:  # a broken numba install: the reference runs
            _loaded = False
            _how = f"plain NumPy (numba cannot be imported: {type(exc).__name__}: {exc})"
            return False
        try:
            compiled = {name: numba.njit(cache=True)(fn) for name, fn in _PLAIN.items()}
            _how = f"compiled (numba {numba.__version__}, on-disk cache)"
        except RuntimeError:  # "cannot cache function ...: no locator available"
            compiled = {name: numba.njit(cache=False)(fn) for name, fn in _PLAIN.items()}
            _how = f"compiled (numba {numba.__version__}, no writable cache: compiled in memory)"
        else:
            problem = cache_problem(compiled)
            if problem is not None:  # it would raise mid-run: the plain path, said once
                _loaded = False
                _how = f"plain NumPy (numba's cache cannot be used: {problem})"
                warnings.warn(
                    f"numba's cache cannot be used ({problem}); the plain path runs (the same "
                    "results to rounding, slower); remove the cache folder to compile again",
                    RuntimeWarning,  # this module imports nothing of the package
                    stacklevel=3,
                )
                return False
        # the kernels call each other through this module's globals: numba resolves them
        # when it compiles a caller, so every name must be a compiled kernel by then
        globals().update(compiled)
        _loaded = True
        return True


#: Bytes written to a numba cache folder to check it has room for a compiled kernel.
_CACHE_PROBE_BYTES = 256 << 10


def cache_problem(compiled: Mapping[str, Any]) -> str | None:
    """Why numba's on-disk cache of the kernels cannot be used, or ``None`` when it can.

    numba reads a kernel's cache on its first call and writes it after a compile; a
    corrupted index or data file (``UnpicklingError``), an empty one (``EOFError``) or a
    full disk (``OSError`` 28) would raise then, in the middle of a run. So every index
    and the data files it names are read here, and the cache folder must take a
    :data:`_CACHE_PROBE_BYTES` file.

    Args:
        compiled: numba dispatchers made with ``cache=True``.
    """
    folders: set[str] = set()
    for name, dispatcher in compiled.items():
        cache: Any = getattr(dispatcher, "_cache", None)
        cache_file: Any = getattr(cache, "_cache_file", None)
        if cache is None or cache_file is None:
            continue
        folders.add(str(cache.cache_path))
        try:
            entries = cache_file._load_index()
            for data_name in entries.values():
                if os.path.exists(cache_file._data_path(data_name)):
                    cache_file._load_data(data_name)
        except Exception as exc:  # noqa: BLE001 - any failure to read it means: do not use it
            return (
                f"{name}'s cache in {cache.cache_path} is unreadable: {type(exc).__name__}: {exc}"
            )
    for folder in sorted(folders):
        while not os.path.isdir(folder) and os.path.dirname(folder) != folder:
            folder = os.path.dirname(folder)  # made on the first save: its parent takes it
        probe = os.path.join(folder, f".pinfollow-probe-{os.getpid()}")
        try:
            with open(probe, "wb") as fh:
                fh.write(b"\0" * _CACHE_PROBE_BYTES)
                fh.flush()  # no fsync: the space is reserved at write (ENOSPC), and cheap
        except OSError as exc:
            return f"{folder} cannot be written: {exc.strerror or exc}"
        finally:
            with contextlib.suppress(OSError):
                os.unlink(probe)
    return None


def status() -> str:
    """How the kernels run in this process (``"compiled (numba 0.61, on-disk cache)"`` ...)."""
    if not _wanted and _loaded is None:
        return "plain NumPy (switched off: pinfollow.fast.kernels.use_compiled(False))"
    return _how


#: Status codes of the kernels.
OK = 0
SINGULAR = 1  # exactly singular and undamped: the caller takes its reference (NumPy) path
BAD_MEASUREMENT = 2
NOT_FINITE = 3  # the command overflowed (a finite but huge input): nothing was updated


@kernel
def smallest_eigenvalue_sym(A: np.ndarray, m: int) -> float:
    """Smallest eigenvalue of a symmetric m × m matrix, m ≤ 3 (closed forms)."""
    if m == 1:
        return A[0, 0]
    if m == 2:
        a, b, c = A[0, 0], A[0, 1], A[1, 1]
        return 0.5 * (a + c) - math.sqrt(max(0.25 * (a - c) ** 2 + b * b, 0.0))
    # m == 3: trigonometric solution of the characteristic cubic
    p1 = A[0, 1] ** 2 + A[0, 2] ** 2 + A[1, 2] ** 2
    tr = A[0, 0] + A[1, 1] + A[2, 2]
    qm = tr / 3.0
    if p1 == 0.0:
        return min(A[0, 0], min(A[1, 1], A[2, 2]))
    p2 = (A[0, 0] - qm) ** 2 + (A[1, 1] - qm) ** 2 + (A[2, 2] - qm) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b00, b11, b22 = (A[0, 0] - qm) / p, (A[1, 1] - qm) / p, (A[2, 2] - qm) / p
    b01, b02, b12 = A[0, 1] / p, A[0, 2] / p, A[1, 2] / p
    det_b = (
        b00 * (b11 * b22 - b12 * b12)
        - b01 * (b01 * b22 - b12 * b02)
        + b02 * (b01 * b12 - b11 * b02)
    )
    r = min(max(0.5 * det_b, -1.0), 1.0)
    phi = math.acos(r) / 3.0
    return qm + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


@kernel
def solve_task(
    J6: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    inv_w: np.ndarray,
    v: np.ndarray,
    hat: np.ndarray,
    threshold: float,
    max_damping: float,
    sel: np.ndarray,
    out: np.ndarray,
    diag: np.ndarray,
) -> int:
    """Eq. 4 for positive diagonal weights; writes ``q̇[sel]`` into ``out``.

    ``J = J6[rows][:, cols]`` (m ≤ 3), ``q̇ = q̂̇ + W⁻¹Jᵀ (JW⁻¹Jᵀ + λ²I)⁻¹ (v − J q̂̇)``.
    ``diag`` receives σ (smallest eigenvalue of JW⁻¹Jᵀ) and λ².

    Returns:
        ``OK``, or ``SINGULAR`` when the matrix is singular and damping is off.
    """
    m = rows.size
    n = cols.size
    J = np.empty((m, n))
    r = np.empty(m)
    for i in range(m):
        acc = v[i]
        for j in range(n):
            val = J6[rows[i], cols[j]]
            J[i, j] = val
            acc -= val * hat[j]
        r[i] = acc
    A = np.zeros((m, m))
    for i in range(m):
        for k in range(i, m):
            acc = 0.0
            for j in range(n):
                acc += J[i, j] * inv_w[j] * J[k, j]
            A[i, k] = acc
            A[k, i] = acc
    sigma = smallest_eigenvalue_sym(A, m)
    lam2 = 0.0
    if sigma < threshold and threshold > 0.0:
        ratio = max(sigma, 0.0) / threshold
        lam2 = max_damping * (1.0 - ratio * ratio)
    diag[0] = sigma
    diag[1] = lam2
    for i in range(m):
        A[i, i] += lam2
    # Cholesky A = L Lᵀ, then y = A⁻¹ r
    L = np.zeros((m, m))
    for i in range(m):
        for k in range(i + 1):
            acc = A[i, k]
            for j in range(k):
                acc -= L[i, j] * L[k, j]
            if i == k:
                if acc <= 0.0:
                    return SINGULAR
                L[i, i] = math.sqrt(acc)
            else:
                L[i, k] = acc / L[k, k]
    y = np.empty(m)
    for i in range(m):
        acc = r[i]
        for j in range(i):
            acc -= L[i, j] * y[j]
        y[i] = acc / L[i, i]
    for i in range(m - 1, -1, -1):
        acc = y[i]
        for j in range(i + 1, m):
            acc -= L[j, i] * y[j]
        y[i] = acc / L[i, i]
    for s in range(sel.size):
        j = sel[s]
        acc = 0.0
        for i in range(m):
            acc += J[i, j] * y[i]
        out[s] = hat[j] + inv_w[j] * acc
    return OK


# -- buffer layouts --------------------------------------------------------------------------


class Layout:
    """Named fields packed one after the other into one flat buffer.

    Header fields (size 1) come first, in the order given, so that their positions are
    constants the kernels can use; array fields follow. Built once per plan.

    Args:
        fields: ``(name, size)`` pairs, in buffer order.
    """

    def __init__(self, fields: Sequence[tuple[str, int]]):
        self.names: tuple[str, ...] = tuple(name for name, _ in fields)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"layout: a field name is repeated in {self.names}")
        self._start: dict[str, int] = {}
        self._size: dict[str, int] = {}
        at = 0
        for name, size in fields:
            if size < 0:
                raise ValueError(f"layout: field {name!r} has a negative size {size}")
            self._start[name], self._size[name] = at, int(size)
            at += int(size)
        self.total = at

    def start(self, name: str) -> int:
        """Index of the field's first entry."""
        return self._start[name]

    def size(self, name: str) -> int:
        """Number of entries of the field."""
        return self._size[name]

    def slice(self, name: str) -> slice:
        """The field's entries as a slice of the buffer."""
        s = self._start[name]
        return slice(s, s + self._size[name])

    def pack(self, values: Mapping[str, Any], dtype: Any) -> np.ndarray:
        """A buffer holding ``values`` by field name (fields not given: zero).

        Raises:
            ValueError: An unknown field, or a value of the wrong size.
        """
        buf = np.zeros(self.total, dtype=dtype)
        for name, value in values.items():
            if name not in self._start:
                raise ValueError(f"layout: no field {name!r}; fields: {', '.join(self.names)}")
            arr = np.asarray(value, dtype=dtype).reshape(-1)
            if arr.size != self._size[name]:
                raise ValueError(
                    f"layout: field {name!r} has {self._size[name]} entries, got {arr.size}"
                )
            buf[self.slice(name)] = arr
        return buf


def _header(names: Sequence[str]) -> dict[str, int]:
    """Positions of header fields (each of size 1), in order."""
    return {name: i for i, name in enumerate(names)}


def _packed(
    floats: Layout,
    ints: Layout,
    float_values: Mapping[str, Any],
    int_values: Mapping[str, Any],
    arrays: Sequence[str],
) -> tuple[np.ndarray, np.ndarray]:
    """Both buffers of a plan; the int header's ``@field`` entries get each array's start."""
    starts = {}
    for name in arrays:
        layout = floats if name in floats.names else ints
        starts[f"@{name}"] = layout.start(name)
    return floats.pack(float_values, np.float64), ints.pack({**int_values, **starts}, np.int64)


# The agent tick (task_step, intent_filter_step, reach_step).
#: Header of the float buffer: α, synergy flag, ε, λ²_max, then σ and λ² of the last call.
TICK_FLOAT_HEADER = ("alpha", "synergy", "threshold", "max_damping", "sigma", "lambda2")
#: Array fields of the float buffer: q̂, K, W⁻¹ and the q̂̇ scratch over the active columns
#: (n each), then the new estimate's scratch (m), kept until the command is known finite.
TICK_FLOAT_ARRAYS = ("q_ref", "gains", "inv_w", "hat", "estimate")
#: Array fields of the int buffer: task rows (m), active columns (n), output positions (nsel).
TICK_INT_ARRAYS = ("rows", "cols", "sel")
#: Header of the int buffer: sizes, the posture mode, then the start of every array field.
TICK_INT_HEADER = (
    "m",
    "n",
    "hat_mode",
    "nsel",
    *(f"@{a}" for a in TICK_FLOAT_ARRAYS + TICK_INT_ARRAYS),
)
_TF, _TI = _header(TICK_FLOAT_HEADER), _header(TICK_INT_HEADER)
F_ALPHA, F_SYNERGY, F_THRESHOLD = _TF["alpha"], _TF["synergy"], _TF["threshold"]
F_MAX_DAMPING, F_SIGMA, F_LAMBDA2 = _TF["max_damping"], _TF["sigma"], _TF["lambda2"]
I_M, I_N, I_HAT_MODE, I_NSEL = _TI["m"], _TI["n"], _TI["hat_mode"], _TI["nsel"]
I_Q_REF, I_GAINS, I_INV_W, I_HAT = _TI["@q_ref"], _TI["@gains"], _TI["@inv_w"], _TI["@hat"]
I_ESTIMATE = _TI["@estimate"]
I_ROWS, I_COLS, I_SEL = _TI["@rows"], _TI["@cols"], _TI["@sel"]

#: hat_mode values: no posture term; q̂̇ = −K (q − q̂) computed in the kernel (revolute and
#: prismatic joints only, whose configuration and tangent indices agree); q̂̇ given.
HAT_NONE, HAT_EUCLIDEAN, HAT_GIVEN = 0, 1, 2


def tick_layout(m: int, n: int, nsel: int) -> tuple[Layout, Layout]:
    """The float and int buffer layouts of an agent's tick (m task rows, n columns)."""
    fsizes = {"estimate": m}
    floats = Layout(
        [*((h, 1) for h in TICK_FLOAT_HEADER), *((a, fsizes.get(a, n)) for a in TICK_FLOAT_ARRAYS)]
    )
    sizes = {"rows": m, "cols": n, "sel": nsel}
    ints = Layout([*((h, 1) for h in TICK_INT_HEADER), *((a, sizes[a]) for a in TICK_INT_ARRAYS)])
    return floats, ints


@dataclass
class TickPlan:
    """Packed arrays of one agent's compiled tick.

    Attributes:
        fbuf: Floats, laid out by ``floats`` (:data:`TICK_FLOAT_HEADER`, then q̂, K, W⁻¹, q̂̇).
        ibuf: Ints, laid out by ``ints`` (:data:`TICK_INT_HEADER`, then rows, cols, sel).
        hat_mode: How q̂̇ is obtained (HAT_NONE, HAT_EUCLIDEAN, HAT_GIVEN).
        out: Output buffer (nsel,).
        zeros_m: A zero task vector (m,).
        floats: Layout of ``fbuf``.
        ints: Layout of ``ibuf``.
    """

    fbuf: np.ndarray
    ibuf: np.ndarray
    hat_mode: int
    out: np.ndarray
    zeros_m: np.ndarray
    floats: Layout
    ints: Layout

    @property
    def sigma(self) -> float:
        """σ of the last call (smallest eigenvalue of JW⁻¹Jᵀ)."""
        return float(self.fbuf[F_SIGMA])

    @property
    def damping(self) -> float:
        """λ² of the last call."""
        return float(self.fbuf[F_LAMBDA2])

    def set_hat(self, hat: np.ndarray) -> None:
        """Give q̂̇ (HAT_GIVEN mode), over the active columns."""
        self.fbuf[self.floats.slice("hat")] = hat


def make_plan(
    inv_w: np.ndarray,
    threshold: float,
    max_damping: float,
    rows: np.ndarray,
    cols: np.ndarray,
    sel: np.ndarray,
    *,
    hat_mode: int = HAT_NONE,
    q_ref: np.ndarray | None = None,
    gains: np.ndarray | None = None,
    alpha: float = 0.0,
    use_synergy: bool = False,
) -> TickPlan | None:
    """The compiled tick's plan for an agent, or ``None`` without numba or for m > 3.

    Args:
        inv_w: W⁻¹ over the active columns (n,), positive and finite.
        threshold: ε of the damping.
        max_damping: λ²_max of the damping.
        rows: Task rows of the 6 × nv frame Jacobian (m,).
        cols: Tangent indices of the active joints (n,).
        sel: Positions in ``0..n-1`` of the velocities the agent outputs.
        hat_mode: How the posture velocity q̂̇ is obtained (HAT_NONE, HAT_EUCLIDEAN, HAT_GIVEN).
        q_ref: q̂ over the active columns (HAT_EUCLIDEAN).
        gains: K over the active columns (HAT_EUCLIDEAN, HAT_GIVEN: unused).
        alpha: α of the intent filter (followers) [1/s].
        use_synergy: Whether the estimate is updated (followers).
    """
    if rows.size > 3 or not load():
        return None
    m, n, nsel = rows.size, cols.size, sel.size
    floats, ints = tick_layout(m, n, nsel)
    zeros = np.zeros(n)
    fbuf, ibuf = _packed(
        floats,
        ints,
        {
            "alpha": alpha,
            "synergy": float(use_synergy),
            "threshold": threshold,
            "max_damping": max_damping,
            "q_ref": zeros if q_ref is None else q_ref,
            "gains": zeros if gains is None else gains,
            "inv_w": inv_w,
        },
        {
            "m": m,
            "n": n,
            "hat_mode": hat_mode,
            "nsel": nsel,
            "rows": rows,
            "cols": cols,
            "sel": sel,
        },
        TICK_FLOAT_ARRAYS + TICK_INT_ARRAYS,
    )
    return TickPlan(fbuf, ibuf, hat_mode, np.zeros(nsel), np.zeros(m), floats, ints)


@kernel
def task_step(J6: np.ndarray, q: np.ndarray, v: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray,
              out: np.ndarray) -> int:  # fmt: skip
    """Eq. 4 for one agent: ``out = [J# v + N q̂̇]_sel`` at ``q`` (packed arguments)."""
    m, n, hat_mode, nsel = ibuf[I_M], ibuf[I_N], ibuf[I_HAT_MODE], ibuf[I_NSEL]
    rows = ibuf[ibuf[I_ROWS] : ibuf[I_ROWS] + m]
    cols = ibuf[ibuf[I_COLS] : ibuf[I_COLS] + n]
    sel = ibuf[ibuf[I_SEL] : ibuf[I_SEL] + nsel]
    q_ref = fbuf[ibuf[I_Q_REF] : ibuf[I_Q_REF] + n]
    gains = fbuf[ibuf[I_GAINS] : ibuf[I_GAINS] + n]
    inv_w = fbuf[ibuf[I_INV_W] : ibuf[I_INV_W] + n]
    hat = fbuf[ibuf[I_HAT] : ibuf[I_HAT] + n]
    if hat_mode == HAT_NONE:
        for j in range(n):
            hat[j] = 0.0
    elif hat_mode == HAT_EUCLIDEAN:
        for j in range(n):
            hat[j] = -gains[j] * (q[cols[j]] - q_ref[j])
    diag = fbuf[F_SIGMA : F_LAMBDA2 + 1]
    return solve_task(
        J6, rows, cols, inv_w, v, hat, fbuf[F_THRESHOLD], fbuf[F_MAX_DAMPING], sel, out, diag
    )


@kernel
def intent_filter_step(J6: np.ndarray, q: np.ndarray, xdot: np.ndarray, observed: bool,
                       dt: float, v_F: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray,
                       out: np.ndarray) -> int:  # fmt: skip
    """One tick of the intent-filter follower (eq. 6 lines 2–3), in place.

    Checks the measurements (``q`` and ``ẋ`` finite, ``0 < dt < inf``), computes
    ``v_F − a·(v_F − ẋ)`` with ``a = min(α·dt, 1)`` when ``observed`` (the explicit Euler
    step of eq. 6 line 3, kept a convex average: it is unstable for α·dt > 2), then
    :func:`task_step` with it; ``v_F`` takes the new estimate only when the command is
    finite.

    Returns:
        ``OK``; else nothing was updated: ``SINGULAR`` (the caller takes its reference
        path), ``BAD_MEASUREMENT`` (a non-finite input) or ``NOT_FINITE`` (a command
        beyond the float range, from a finite but huge input).
    """
    if not (dt > 0.0 and math.isfinite(dt)):
        return BAD_MEASUREMENT
    for i in range(q.size):
        if not math.isfinite(q[i]):
            return BAD_MEASUREMENT
    v = v_F
    if observed:
        for i in range(xdot.size):
            if not math.isfinite(xdot[i]):
                return BAD_MEASUREMENT
        if fbuf[F_SYNERGY] != 0.0:
            gain = dt * fbuf[F_ALPHA]
            if gain > 1.0:
                gain = 1.0
            v = fbuf[ibuf[I_ESTIMATE] : ibuf[I_ESTIMATE] + v_F.size]
            for i in range(v_F.size):
                v[i] = v_F[i] - gain * (v_F[i] - xdot[i])
    status = task_step(J6, q, v, fbuf, ibuf, out)
    if status != OK:
        return status
    for k in range(out.size):
        if not math.isfinite(out[k]):
            return NOT_FINITE
    if observed and fbuf[F_SYNERGY] != 0.0:
        for i in range(v_F.size):
            v_F[i] = v[i]
    return OK


@kernel
def reach_step(J6: np.ndarray, position: np.ndarray, q: np.ndarray, x_d: np.ndarray, gain: float,
               v: np.ndarray, fbuf: np.ndarray, ibuf: np.ndarray, out: np.ndarray) -> int:  # fmt: skip
    """An agent that knows the task: ``v = −γ (x − x_d)`` (eq. 2), then :func:`task_step`.

    ``position`` is the frame's world position (3,); ``v`` receives ``v_L`` (m,). The
    compiled twin of :func:`pinfollow.law.task.task_velocity`.
    """
    m = ibuf[I_M]
    rows = ibuf[ibuf[I_ROWS] : ibuf[I_ROWS] + m]
    for i in range(m):
        v[i] = -gain * (position[rows[i]] - x_d[i])
    return task_step(J6, q, v, fbuf, ibuf, out)


# -- the guard's tick (pinfollow.control.guard) -----------------------------------------------------

#: Header of the guard's float buffer: k·dt₀, dt₀, the given speed bound, the speed
#: factor, the singular threshold.
GUARD_FLOAT_HEADER = ("limit_dt", "nominal_dt", "speed", "factor", "singular")
#: Array fields of the guard's float buffer: W⁻¹ and v̄ of the active joints (n each);
#: the range-check bounds q_min − tol, q_max + tol, the limits moved in by the margin
#: and v̄ of the follower (n_f each); the bounds lo and hi written per tick (n_f each);
#: room for J_L W_L⁻¹ J_Lᵀ and J W⁻¹ Jᵀ (m² each; no allocation per tick).
GUARD_FLOAT_ARRAYS = (
    "inv_w", "speeds", "lo_tol", "hi_tol", "lower_in", "upper_in", "vel", "lo", "hi",
    "A_L", "A",
)  # fmt: skip
#: Array fields of the guard's int buffer: task rows (m), active columns (n), the q index
#: of each follower coordinate (n_f).
GUARD_INT_ARRAYS = ("rows", "cols", "take")
#: Header of the guard's int buffer: sizes, the speed mode, whether limits apply, then the
#: start of every array field.
GUARD_INT_HEADER = (
    "m", "n", "nl", "nf", "speed_mode", "limited",
    *(f"@{a}" for a in GUARD_FLOAT_ARRAYS + GUARD_INT_ARRAYS),
)  # fmt: skip
_GF, _GI = _header(GUARD_FLOAT_HEADER), _header(GUARD_INT_HEADER)
G_LIMIT_DT, G_NOMINAL_DT, G_SPEED = _GF["limit_dt"], _GF["nominal_dt"], _GF["speed"]
G_FACTOR, G_SINGULAR = _GF["factor"], _GF["singular"]
GI_M, GI_N, GI_NL, GI_NF = _GI["m"], _GI["n"], _GI["nl"], _GI["nf"]
GI_SPEED_MODE, GI_LIMITED = _GI["speed_mode"], _GI["limited"]
GI_INV_W, GI_SPEEDS, GI_LO_TOL, GI_HI_TOL = (
    _GI["@inv_w"],
    _GI["@speeds"],
    _GI["@lo_tol"],
    _GI["@hi_tol"],
)
GI_LOWER_IN, GI_UPPER_IN, GI_VEL = _GI["@lower_in"], _GI["@upper_in"], _GI["@vel"]
GI_LO, GI_HI, GI_A_L, GI_A = _GI["@lo"], _GI["@hi"], _GI["@A_L"], _GI["@A"]
GI_ROWS, GI_COLS, GI_TAKE = _GI["@rows"], _GI["@cols"], _GI["@take"]

#: How the guard bounds ‖ẋ‖: a given speed, no bound, or factor · Σᵢ ‖Jᵢ‖ v̄ᵢ + 1e-3.
SPEED_GIVEN, SPEED_NONE, SPEED_DERIVED = 0, 1, 2


def guard_layout(m: int, n: int, n_f: int) -> tuple[Layout, Layout]:
    """The float and int buffer layouts of the guard's tick."""
    fsizes = {"inv_w": n, "speeds": n, "A_L": m * m, "A": m * m}
    floats = Layout(
        [
            *((h, 1) for h in GUARD_FLOAT_HEADER),
            *((a, fsizes.get(a, n_f)) for a in GUARD_FLOAT_ARRAYS),
        ]
    )
    isizes = {"rows": m, "cols": n, "take": n_f}
    ints = Layout(
        [*((h, 1) for h in GUARD_INT_HEADER), *((a, isizes[a]) for a in GUARD_INT_ARRAYS)]
    )
    return floats, ints


def pack_guard(
    floats: Layout, ints: Layout, float_values: Mapping[str, Any], int_values: Mapping[str, Any]
) -> tuple[np.ndarray, np.ndarray]:
    """The guard's two buffers (``@field`` header entries filled in)."""
    return _packed(floats, ints, float_values, int_values, GUARD_FLOAT_ARRAYS + GUARD_INT_ARRAYS)


#: Results of the guard kernels (low 3 bits) and flags (near-singular leader, task).
GUARD_OK = 0
GUARD_SLOW = 1  # a fault or an unusual input: nothing was changed, the reference decides
GUARD_INNER = 2  # the compiled follower tick declined: the follower's own step redoes it
GUARD_BAD_COMMAND = 3  # the command is not finite
GUARD_OVER = 4  # the command leaves [lo, hi]: saturation
GUARD_STATUS = 7
GUARD_NEAR_LEADER = 8
GUARD_NEAR_TASK = 16


@kernel
def guard_measure(J6: np.ndarray, q: np.ndarray, xdot: np.ndarray, dt: float, gf: np.ndarray,
                  gi: np.ndarray, rec: np.ndarray) -> int:  # fmt: skip
    """The guard's checks and records of one tick with an observed ``ẋ`` (packed arguments).

    Checks that ``q``, ``ẋ`` and ``dt`` are finite, ``0 < dt ≤ k·dt₀``, the follower's
    joints are within range and ‖ẋ‖ is below its bound; writes ``rec`` (σ_L, σ, NaN,
    then zeros) and the velocity bounds ``lo``, ``hi`` over ``h = max(dt₀, dt)`` into
    ``gf``. Reads nothing else and changes nothing else.

    Returns:
        ``GUARD_OK`` (with the near-singular flags), or ``GUARD_SLOW`` when anything is off.
    """
    m, n, n_l, n_f = gi[GI_M], gi[GI_N], gi[GI_NL], gi[GI_NF]
    rows = gi[gi[GI_ROWS] : gi[GI_ROWS] + m]
    cols = gi[gi[GI_COLS] : gi[GI_COLS] + n]
    take = gi[gi[GI_TAKE] : gi[GI_TAKE] + n_f]
    inv_w = gf[gi[GI_INV_W] : gi[GI_INV_W] + n]
    speeds = gf[gi[GI_SPEEDS] : gi[GI_SPEEDS] + n]
    lo_tol = gf[gi[GI_LO_TOL] : gi[GI_LO_TOL] + n_f]
    hi_tol = gf[gi[GI_HI_TOL] : gi[GI_HI_TOL] + n_f]
    lower_in = gf[gi[GI_LOWER_IN] : gi[GI_LOWER_IN] + n_f]
    upper_in = gf[gi[GI_UPPER_IN] : gi[GI_UPPER_IN] + n_f]
    vel = gf[gi[GI_VEL] : gi[GI_VEL] + n_f]
    lo = gf[gi[GI_LO] : gi[GI_LO] + n_f]
    hi = gf[gi[GI_HI] : gi[GI_HI] + n_f]
    if not (dt > 0.0 and math.isfinite(dt)) or dt > gf[G_LIMIT_DT]:
        return GUARD_SLOW
    for i in range(q.size):
        if not math.isfinite(q[i]):
            return GUARD_SLOW
    for i in range(xdot.size):
        if not math.isfinite(xdot[i]):
            return GUARD_SLOW
    limited = gi[GI_LIMITED] != 0
    if limited:
        for k in range(n_f):
            qk = q[take[k]]
            if qk < lo_tol[k] or qk > hi_tol[k]:
                return GUARD_SLOW
    A_L = gf[gi[GI_A_L] : gi[GI_A_L] + m * m].reshape((m, m))
    A = gf[gi[GI_A] : gi[GI_A] + m * m].reshape((m, m))
    # J_L W_L⁻¹ J_Lᵀ and J W⁻¹ Jᵀ (J = J6[rows][:, cols]), accumulated as (J_ij w_j) J_kj
    # like the reference
    for i in range(m):
        for k in range(i, m):
            acc = 0.0
            for j in range(n_l):
                acc += J6[rows[i], cols[j]] * inv_w[j] * J6[rows[k], cols[j]]
            A_L[i, k] = acc
            A_L[k, i] = acc
            for j in range(n_l, n):
                acc += J6[rows[i], cols[j]] * inv_w[j] * J6[rows[k], cols[j]]
            A[i, k] = acc
            A[k, i] = acc
    sigma_L = smallest_eigenvalue_sym(A_L, m)
    sigma = smallest_eigenvalue_sym(A, m)
    mode = gi[GI_SPEED_MODE]
    if mode != SPEED_NONE:
        bound = gf[G_SPEED]
        if mode == SPEED_DERIVED:
            reach = 0.0
            for j in range(n):
                col = 0.0
                for i in range(m):
                    col += J6[rows[i], cols[j]] * J6[rows[i], cols[j]]
                reach += math.sqrt(col) * speeds[j]
            bound = gf[G_FACTOR] * reach + 1e-3
        s2 = 0.0
        for i in range(xdot.size):
            s2 += xdot[i] * xdot[i]
        if math.sqrt(s2) > bound:
            return GUARD_SLOW
    rec[0] = sigma_L
    rec[1] = sigma
    rec[2] = np.nan
    for i in range(3, rec.size):
        rec[i] = 0.0
    if limited:
        h = max(gf[G_NOMINAL_DT], dt)
        for k in range(n_f):
            qk = q[take[k]]
            lo[k] = min(max((lower_in[k] - qk) / h, -vel[k]), 0.0)
            hi[k] = min(max((upper_in[k] - qk) / h, 0.0), vel[k])
    eps = gf[G_SINGULAR]
    flags = GUARD_OK
    if sigma_L < eps:
        flags |= GUARD_NEAR_LEADER
    if sigma < eps:
        flags |= GUARD_NEAR_TASK
    return flags


@kernel
def guard_command(u: np.ndarray, gf: np.ndarray, gi: np.ndarray) -> int:
    """``GUARD_OK`` when the command ``u`` (n_f,) is finite and within ``[lo, hi]``.

    Returns:
        ``GUARD_OK``, ``GUARD_BAD_COMMAND`` (not finite) or ``GUARD_OVER`` (outside the
        bounds :func:`guard_measure` wrote).
    """
    n_f = gi[GI_NF]
    for k in range(u.size):
        if not math.isfinite(u[k]):
            return GUARD_BAD_COMMAND
    if gi[GI_LIMITED] != 0:
        lo = gf[gi[GI_LO] : gi[GI_LO] + n_f]
        hi = gf[gi[GI_HI] : gi[GI_HI] + n_f]
        for k in range(n_f):
            if u[k] < lo[k] or u[k] > hi[k]:
                return GUARD_OVER
    return GUARD_OK


@kernel
def guarded_intent_step(J6: np.ndarray, q: np.ndarray, xdot: np.ndarray, dt: float,
                        gf: np.ndarray, gi: np.ndarray, rec: np.ndarray, v_F: np.ndarray,
                        fbuf: np.ndarray, ibuf: np.ndarray, out: np.ndarray) -> int:  # fmt: skip
    """The guarded intent-filter tick in one compiled call.

    :func:`guard_measure`, then :func:`intent_filter_step` (which caps ``α·dt`` at 1), then
    :func:`guard_command`. ``J6`` serves both (the same model and ``q`` give the follower
    the same Jacobian).

    Returns:
        ``GUARD_SLOW`` (nothing changed), ``GUARD_INNER`` (the follower's kernel declined,
        ``v_F`` unchanged: the follower's own step redoes the tick), else
        :func:`guard_command`'s result, with the flags of :func:`guard_measure`; ``rec[2]``
        then holds λ².
    """
    flags = guard_measure(J6, q, xdot, dt, gf, gi, rec)
    if flags & GUARD_STATUS:
        return flags
    if intent_filter_step(J6, q, xdot, True, dt, v_F, fbuf, ibuf, out) != OK:
        return flags | GUARD_INNER
    rec[2] = fbuf[F_LAMBDA2]
    return flags | guard_command(out, gf, gi)
