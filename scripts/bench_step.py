"""Benchmark of the control step against Pinocchio's own kinematics and against pink.

Every figure is a ratio to a baseline measured in the same process, because machines are
noisy: the baseline is ``pin.forwardKinematics`` + ``pin.computeFrameJacobian`` on the same
model (the least a follower step has to do).

    python scripts/bench_step.py                       # print the table
    python scripts/bench_step.py --save out.json       # also save the figures
    python scripts/bench_step.py --compare a.json b.json
    python scripts/bench_step.py --from docs/bench_step.json --blocks DIR   # the docs' tables

Figures (median over >= 2000 calls after warm-up, timed in batches of 20 calls):
  follower   one follower step: measurements in, joint velocities out, estimate updated
             (the intent filter itself, IntentFilterFollower.step)
  guarded    the same behind the safety stage the configs put around it
             (scenario.controller, a pinfollow.control.guard.Guard: measurement checks, joint
             limits, conditioning records)
  reference  the follower step without the compiled kernels (its NumPy reference,
             IntentFilterFollower.step_reference)
  loop       one whole simulated step (leader + follower + integrate + record)
  floats loop the same with the kernels off (kernels.use_compiled(False): a single
             `pinfollow run`, or an install without numba): the guard's tick on its
             `floats` backend, the leader on NumPy
  pink       pink's solve_ik (daqp) on the same robot: frame position + posture tasks
  trials     CPU time of a 168 s trial at 50 Hz (8400 steps) on the 3-link arm: the paper's
             leader (configs/sagittal_reach.yaml) and an experiment trial with a simulated
             participant (configs/experiment_3link.yaml, the PC condition)

docs/bench_step.json holds the figures that README.md and docs/performance.md quote
(`--save docs/bench_step.json`); `--from` renders those tables from it
(scripts/docblocks.py checks that the pages show them).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import pinfollow as pf
from pinfollow.control.guard import Guard
from pinfollow.fast import kernels

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchmachine  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
MODELS = {
    "3-link": ROOT / "configs" / "paper_3link.yaml",
    "ur5 (6-DoF)": ROOT / "configs" / "ur5_base_leader.yaml",
    "human trunk+arm": ROOT / "configs" / "human_prosthetic_elbow.yaml",
}
BATCH = 20


def time_calls(fn, calls: int, warmup: int = 200) -> dict[str, float]:
    """Median and 95th percentile of one call [µs], timed in batches of BATCH calls."""
    for _ in range(warmup):
        fn()
    per_call = []
    for _ in range(max(calls // BATCH, 1)):
        t0 = time.perf_counter_ns()
        for _ in range(BATCH):
            fn()
        per_call.append((time.perf_counter_ns() - t0) / BATCH / 1e3)
    per_call.sort()
    return {
        "median_us": statistics.median(per_call),
        "p95_us": per_call[int(0.95 * (len(per_call) - 1))],
    }


def states(scenario: pf.Scenario, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Measurements (q, ẋ) from a real run of the scenario, cycled by the benchmark."""
    traj = pf.simulate(scenario)
    idx = np.linspace(0, len(traj) - 1, n).astype(int)
    return [(traj.q[i].copy(), traj.xdot[i].copy()) for i in idx]


def bench_model(name: str, path: Path, calls: int) -> dict[str, dict[str, float]]:
    """All per-step figures of one model."""
    scenario = pf.load_config(path)
    model = scenario.robot.model
    data = model.createData()
    fid = scenario.task.frame_id
    samples = states(scenario, 64)
    it = {"i": 0}

    def sample() -> tuple[np.ndarray, np.ndarray]:
        it["i"] = (it["i"] + 1) % len(samples)
        return samples[it["i"]]

    def baseline() -> None:
        q, _ = sample()
        pin.forwardKinematics(model, data, q)
        pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)

    guarded = scenario.controller  # the follower behind the safety stage
    follower = scenario.follower  # the intent filter itself
    dt = scenario.dt

    def follower_step() -> None:
        q, xdot = sample()
        follower.step(q, xdot, dt)

    def guarded_step() -> None:
        q, xdot = sample()
        guarded.step(q, xdot, dt)

    def follower_reference() -> None:
        q, xdot = sample()
        follower.step_reference(q, xdot, dt)

    out = {
        "baseline": time_calls(baseline, calls),
        "follower": time_calls(follower_step, calls),
        "reference": time_calls(follower_reference, calls),
    }
    if isinstance(guarded, Guard):  # the config's safety stage is on
        guarded.reset()
        out["guarded"] = time_calls(guarded_step, calls)
    guarded.reset()

    # whole simulated step: a run of `calls` steps, timed as a whole, several times
    short = pf.load_config(path, {"simulation.duration": calls * scenario.dt})
    pf.simulate(short)  # warm-up
    runs = []
    for _ in range(5):
        t0 = time.perf_counter_ns()
        traj = pf.simulate(short)
        runs.append((time.perf_counter_ns() - t0) / len(traj) / 1e3)
    out["loop"] = {"median_us": statistics.median(runs), "p95_us": max(runs)}
    # the same with the kernels off (a single `pinfollow run`: the guard's floats backend)
    previous = kernels.use_compiled(False)
    try:
        floats = pf.load_config(path, {"simulation.duration": calls * scenario.dt})
        pf.simulate(floats)
        runs = []
        for _ in range(5):
            t0 = time.perf_counter_ns()
            traj = pf.simulate(floats)
            runs.append((time.perf_counter_ns() - t0) / len(traj) / 1e3)
    finally:
        kernels.use_compiled(previous)
    out["floats_loop"] = {"median_us": statistics.median(runs), "p95_us": max(runs)}

    pink_time = bench_pink(scenario, samples, calls)
    if pink_time is not None:
        out["pink"] = pink_time
    print(f"  measured {name}", file=sys.stderr)
    return out


def bench_pink(scenario: pf.Scenario, samples: list, calls: int) -> dict[str, float] | None:
    """pink's solve_ik with a frame-position task and a posture task (daqp backend)."""
    try:
        import pink
        from pink.tasks import FrameTask, PostureTask
    except ImportError:
        print(
            "  pink not installed (pip install pinfollow[bench]): no pink figure", file=sys.stderr
        )
        return None
    model = scenario.robot.model
    data = model.createData()
    frame = scenario.task.frame
    configuration = pink.Configuration(model, data, samples[0][0])
    frame_task = FrameTask(frame, position_cost=1.0, orientation_cost=0.0)
    posture_task = PostureTask(cost=1e-2)
    posture_task.set_target(scenario.posture.reference)
    target = pin.SE3(np.eye(3), np.zeros(3))
    it = {"i": 0}

    def pink_step() -> None:
        it["i"] = (it["i"] + 1) % len(samples)
        q = samples[it["i"]][0]
        configuration.update(q)
        target.translation = configuration.get_transform_frame_to_world(frame).translation + 0.01
        frame_task.set_target(target)
        pink.solve_ik(configuration, [frame_task, posture_task], scenario.dt, solver="daqp",
                      safety_break=False)  # fmt: skip

    return time_calls(pink_step, min(calls, 2000), warmup=50)


#: The trials timed: name → (config, overrides).
TRIALS = {
    "paper leader (configs/sagittal_reach.yaml)": (
        "sagittal_reach.yaml",
        {"simulation.dt": 0.02, "simulation.duration": 168.0},
    ),
    "experiment trial (configs/experiment_3link.yaml, PC, simulated participant)": (
        "experiment_3link.yaml",
        {},
    ),
}


def bench_trial(config: str, over: dict) -> dict[str, float]:
    """CPU time of one 168 s trial (median of 5 after a short warm-up run)."""
    cfg = ROOT / "configs" / config
    scenario = pf.load_config(cfg, over)
    pf.simulate(pf.load_config(cfg, {**over, "simulation.duration": 1.0}))
    cpu = []
    for _ in range(5):
        t0 = time.process_time()
        traj = pf.simulate(scenario)
        cpu.append(time.process_time() - t0)
    return {
        "steps": float(len(traj) - 1),
        "duration_s": float(traj.t[-1]),
        "cpu_s": statistics.median(cpu),
        "cpu_s_max": max(cpu),
    }


def trial_lines(results: dict) -> list[str]:
    """One line per timed trial."""
    return [
        f"168 s {name}, {t['steps']:.0f} steps: {t['cpu_s']:.3f} s CPU "
        f"(median of 5; max {t['cpu_s_max']:.3f} s)"
        for name, t in results["trials"].items()
    ]


def readme_table(results: dict) -> str:
    """README.md's table: follower, guarded and whole step, pink, as µs (× baseline)."""
    lines = [
        "| model | follower step | guarded step | whole simulated step | pink `solve_ik` |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, r in results["models"].items():
        base = r["baseline"]["median_us"]

        def cell(key: str, r: dict = r, base: float = base, digits: int = 1) -> str:
            v = r[key]["median_us"]
            return f"{v:.{digits}f} µs ({v / base:.1f}×)"

        pink = "—"
        if "pink" in r:
            p = r["pink"]["median_us"]
            pink = f"{p:.0f} µs ({p / r['follower']['median_us']:.0f}× the follower step)"
        lines.append(
            f"| {name} | {cell('follower')} | {cell('guarded')} | {cell('loop')} | {pink} |"
        )
    return "\n".join(lines)


def blocks(results: dict) -> dict[str, str]:
    """The blocks of README.md and docs/performance.md (scripts/docblocks.py)."""
    m = results["machine"]
    machine_line = f"{m['cpu']}, {m['cores']} cores, Python {m['python']}, kernels {m['kernels']}"
    return {
        "readme": readme_table(results)
        + "\n\n"
        + "\n".join(f"- {line}" for line in trial_lines(results))
        + f"\n\n(measured on {machine_line})",
        "performance": "```\n" + report(results) + "\n```",
    }


def machine(load_before: float) -> dict[str, object]:
    """What the figures were measured on (scripts/benchmachine.py) and how the kernels ran."""
    return {**benchmachine.machine(load_before), "kernels": kernels.status()}


def report(results: dict) -> str:
    """The table of figures and ratios."""
    lines = [
        "machine: " + ", ".join(f"{k} {v}" for k, v in results["machine"].items()),
        "",
        "| model | baseline FK+J [µs] | follower step [µs] (× baseline) | guarded step [µs] (×) "
        "| reference NumPy step [µs] (×) | whole loop step [µs] (×) | floats loop step [µs] (×) "
        "| pink solve_ik [µs] (pink / follower) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, r in results["models"].items():
        base = r["baseline"]["median_us"]

        def cell(key: str, r: dict = r, base: float = base) -> str:
            if key not in r:
                return "—"
            v = r[key]["median_us"]
            return f"{v:.2f} ({v / base:.1f}×)"

        pink_cell = "—"
        if "pink" in r:
            p = r["pink"]["median_us"]
            pink_cell = f"{p:.1f} ({p / r['follower']['median_us']:.0f}× slower)"
        lines.append(
            f"| {name} | {base:.2f} | {cell('follower')} | {cell('guarded')} "
            f"| {cell('reference')} | {cell('loop')} | {cell('floats_loop')} | {pink_cell} |"
        )
    lines += ["", *trial_lines(results)]
    return "\n".join(lines)


#: Figures saved under their former names (before the backends were named once).
FORMER_NAMES = {"plain": "reference", "plain_loop": "floats_loop"}


def compare(a_path: str, b_path: str) -> str:
    """Side-by-side ratios of two saved runs (b relative to a), also of former names."""
    a, b = json.loads(Path(a_path).read_text()), json.loads(Path(b_path).read_text())
    lines = [f"{'model':18s} {'figure':11s} {'a [µs]':>10s} {'b [µs]':>10s} {'b/a':>6s}"]
    for name in a["models"]:
        if name not in b["models"]:
            continue
        figures_b = {FORMER_NAMES.get(k, k): v for k, v in b["models"][name].items()}
        for key_a, ra in a["models"][name].items():
            key = FORMER_NAMES.get(key_a, key_a)
            rb = figures_b.get(key)
            if rb:
                va, vb = ra["median_us"], rb["median_us"]
                lines.append(f"{name:18s} {key:11s} {va:10.2f} {vb:10.2f} {vb / va:6.2f}")
    return "\n".join(lines)


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--calls", type=int, default=4000, help="calls per figure (default 4000)")
    parser.add_argument("--compare", nargs=2, metavar=("A", "B"), help="compare two saved runs")
    parser.add_argument("--models", nargs="*", choices=list(MODELS), help="only these models")
    benchmachine.add_saved_options(parser, "figures")
    args = parser.parse_args()
    if benchmachine.show_saved(args, parser, blocks, report):
        return 0
    if args.compare:
        print(compare(*args.compare))
        return 0
    load_before = benchmachine.load()
    results: dict = {"machine": {}, "models": {}}
    for name in args.models or MODELS:
        results["models"][name] = bench_model(name, MODELS[name], args.calls)
    results["trials"] = {name: bench_trial(*TRIALS[name]) for name in TRIALS}
    results["machine"] = machine(load_before)  # after the runs: how the kernels ran
    print(report(results))
    benchmachine.save(args.save, results)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
