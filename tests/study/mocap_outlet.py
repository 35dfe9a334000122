"""A motion-capture system for the study's tests: a real LSL ``Mocap`` outlet in its own process.

``python mocap_outlet.py CONFIG NAME SECONDS RATE [--period P] [--occlude MARKER:A:B ...]
[--gap A:B]`` publishes, in real time, the markers of the config's marker set on the 3-link
arm moving along :func:`pinfollow.mocap.synthetic.reaching` (time from the outlet's start),
in the set's lab frame, with no noise: ``MARKER`` not seen (NaN) from ``A`` to ``B`` s of
every period of ``P`` s (``--occlude`` repeated: each marker in its own interval), and no
sample at all from the ``--gap``'s ``A`` to ``B`` s of every period (a stream that stops).
It prints ``ready`` once the outlet exists.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def main() -> int:
    from pinfollow.config import load_config
    from pinfollow.mocap.live import open_mocap_outlet
    from pinfollow.mocap.markerset import MarkerSet
    from pinfollow.mocap.synthetic import reaching, world_positions, world_to_lab

    p = argparse.ArgumentParser()
    p.add_argument("config")
    p.add_argument("name")
    p.add_argument("seconds", type=float)
    p.add_argument("rate", type=float)
    p.add_argument("--period", type=float, default=float("inf"))
    p.add_argument("--occlude", action="append", default=[])
    p.add_argument("--gap", default="")
    a = p.parse_args()
    sc = load_config(a.config)
    model = sc.robot.model
    markers = MarkerSet.from_config(sc.config)
    occluded = []
    for spec in a.occlude:
        name, t0, t1 = spec.split(":")
        occluded.append((markers.names.index(name), float(t0), float(t1)))
    gap = tuple(float(v) for v in a.gap.split(":")) if a.gap else None
    outlet = open_mocap_outlet(markers.names, name=a.name, rate=a.rate)
    print("ready", flush=True)
    start = time.perf_counter()
    k = 0
    while True:
        deadline = start + k / a.rate
        now = time.perf_counter()
        if deadline > now:
            time.sleep(deadline - now)
        s = k / a.rate
        if s > a.seconds:
            return 0
        k += 1
        phase = s % a.period if a.period < float("inf") else s
        if gap is not None and gap[0] <= phase < gap[1]:
            continue
        q = reaching(model, sc.q0, np.array([s]))[0]
        lab = world_to_lab(markers, world_positions(model, markers, q))[0]
        for i, t0, t1 in occluded:
            if t0 <= phase < t1:
                lab[i] = np.nan
        outlet.push_sample(lab.reshape(-1).tolist())


if __name__ == "__main__":
    sys.exit(main())
