"""Synthetic motion capture: markers placed on a model's frames through Pinocchio.

For tests, examples and benchmarks (no package ships upper-limb reaching markers): a
joint trajectory, a marker set and Pinocchio give each marker's world position; the
lab frame of the set (``markers.world``, e.g. a Y-up capture volume) gives what a camera
system would record; noise, occlusions and exporter zeros make it look recorded.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pinocchio as pin

from .kinematics import MarkerKinematics
from .markerset import MarkerSet
from .trial import MarkerTrial

#: The noise of a good optical system [m] (standard deviation per coordinate).
NOISE = 5e-4


def world_positions(model: pin.Model, markers: MarkerSet, q: np.ndarray) -> np.ndarray:
    """World positions of the markers at each configuration (N × M × 3) [m].

    Args:
        model: The Pinocchio model.
        markers: The marker set (every ``at`` known).
        q: Configurations (N × nq), or one (nq,).
    """
    kin = MarkerKinematics(model, markers)
    Q = np.atleast_2d(np.asarray(q, dtype=float))
    return np.array([kin.positions(qk) for qk in Q])


def world_to_lab(markers: MarkerSet, points: np.ndarray) -> np.ndarray:
    """World points (..., 3) in the lab frame of ``markers.world``: ``Rᵀ (x − p)`` [m]."""
    R = np.asarray(markers.world.rotation)
    return (np.asarray(points, dtype=float) - np.asarray(markers.world.translation)) @ R


def record(
    model: pin.Model,
    markers: MarkerSet,
    t: np.ndarray,
    q: np.ndarray,
    *,
    noise: float = NOISE,
    occluded: Mapping[str, tuple[float, float]] | None = None,
    seed: int = 0,
    source: str = "synthetic",
) -> MarkerTrial:
    """What a camera system records of a joint trajectory: lab positions with noise and gaps.

    Args:
        model: The Pinocchio model.
        markers: The marker set (every ``at`` known); ``markers.world`` is the lab frame.
        t: Frame times (N,) [s].
        q: Configurations (N × nq).
        noise: Standard deviation of Gaussian noise per coordinate [m].
        occluded: Marker → ``(t_start, t_stop)`` [s]: not seen (NaN) in that window.
        seed: Seed of the noise.
        source: Name of the trial, for messages.
    """
    lab = world_to_lab(markers, world_positions(model, markers, q))
    rng = np.random.default_rng(seed)
    lab = lab + rng.normal(scale=noise, size=lab.shape) if noise > 0 else lab
    t = np.asarray(t, dtype=float)
    for name, (a, b) in (occluded or {}).items():
        m = markers.names.index(name)
        lab[(t >= a) & (t <= b), m] = np.nan
    return MarkerTrial(t, markers.names, lab, source=source)


def window(
    t: np.ndarray, names: tuple[str, ...], spans: Mapping[str, tuple[float, float]]
) -> np.ndarray:
    """A mask (N × L) that is true for each named marker within its ``(t_start, t_stop)`` [s]."""
    t = np.asarray(t, dtype=float)
    mask = np.zeros((t.size, len(names)), dtype=bool)
    for name, (a, b) in spans.items():
        mask[(t >= a) & (t <= b), names.index(name)] = True
    return mask


def reaching(model: pin.Model, q0: np.ndarray, t: np.ndarray, amplitude: float = 0.3) -> np.ndarray:
    """A smooth joint trajectory about ``q0`` (N × nq).

    Each one-coordinate joint swings ``amplitude · sin(ω_k t)`` [rad or m] at its own
    frequency, kept within its limits.
    """
    t = np.asarray(t, dtype=float)
    Q = np.tile(np.asarray(q0, dtype=float), (t.size, 1))
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nq != 1 or joint.nv != 1:
            continue
        i = joint.idx_q
        omega = 0.6 + 0.37 * jid
        lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
        Q[:, i] = np.clip(q0[i] + amplitude * np.sin(omega * t + 0.5 * jid), lo + 1e-3, hi - 1e-3)
    return Q


def main(argv: list[str] | None = None) -> int:
    """``python -m pinfollow.mocap.synthetic CONFIG OUT``: a synthetic trial of a config's markers.

    The config's model reaches about its ``simulation.initial`` posture (:func:`reaching`)
    and its marker set (``markers:``) is recorded in its lab frame with noise; ``OUT``'s
    suffix picks the format (``.c3d``, ``.xdf``, ``.csv``). ``--static`` records the posture
    held still instead; ``--hide NAME:T0:T1`` hides a marker from T0 to T1 [s];
    ``--truth FILE`` writes the true angles (``t``, ``q.<joint>``).
    """
    import argparse
    import sys

    from ..config import load_config
    from ..errors import PinfollowError
    from .markerset import MarkerSet
    from .report import write_angles
    from .writers import write_c3d, write_csv, write_xdf_trial

    p = argparse.ArgumentParser(
        prog="python -m pinfollow.mocap.synthetic", description=main.__doc__
    )
    p.add_argument("config", help="a config with a markers: section, or a bundled config's name")
    p.add_argument("out", help="the trial to write: .c3d, .xdf or .csv")
    p.add_argument("--duration", type=float, default=10.0, help="[s] (default 10)")
    p.add_argument("--rate", type=float, default=200.0, help="[Hz] (default 200)")
    p.add_argument("--noise", type=float, default=NOISE, help="per coordinate [m] (default 5e-4)")
    p.add_argument(
        "--amplitude", type=float, default=0.3, help="of each joint's swing [rad] (default 0.3)"
    )
    p.add_argument("--static", action="store_true", help="hold the initial posture still")
    p.add_argument("--hide", action="append", default=[], metavar="NAME:T0:T1")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--truth", help="also write the true angles to this CSV")
    args = p.parse_args(argv)
    try:
        scenario = load_config(args.config)
        model = scenario.robot.model
        markers = MarkerSet.from_config(scenario.config, file=args.config)
        t = np.arange(0.0, args.duration, 1.0 / args.rate)
        if args.static:
            q = np.tile(scenario.q0, (t.size, 1))
        else:
            q = reaching(model, scenario.q0, t, args.amplitude)
        hidden = {}
        for item in args.hide:
            name, _, span = item.partition(":")
            a, _, b = span.partition(":")
            markers.marker(name)  # an unknown name: the set's names
            try:
                hidden[name] = (float(a), float(b))
            except ValueError:
                raise PinfollowError(
                    f"--hide {item}: expected NAME:T0:T1 (a marker, two times [s])"
                ) from None
        trial = record(model, markers, t, q, noise=args.noise, occluded=hidden, seed=args.seed)
        suffix = args.out.rsplit(".", 1)[-1].lower()
        writers = {"c3d": write_c3d, "xdf": write_xdf_trial, "csv": write_csv}
        if suffix not in writers:
            raise PinfollowError(f"{args.out}: write a .c3d, .xdf or .csv file")
        writers[suffix](args.out, trial)
        if args.truth:
            write_angles(args.truth, model, t, q)
    except (PinfollowError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {args.out}: {t.size} frames of {len(markers)} markers"
        + (f", {args.truth}" if args.truth else "")
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
