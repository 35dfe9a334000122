"""The same sweep on a local pool (--jobs 2) and on a Dask cluster of 2 single-thread workers.

Starts the cluster itself (a scheduler in this process, ``distributed.LocalCluster`` without
workers, and ``dask worker`` processes on 127.0.0.1 with one thread each), then prints:

1. the sweep's wall time locally (``jobs=2``) and through ``scheduler=`` (best of
   ``--repeat`` runs of each, alternated), the cluster's throughput as a fraction of the
   local pool's, and whether the two ``results.csv`` are byte-identical;
2. the time to the first result on a fresh worker (a new worker process, from the moment
   it is connected): with the compiled kernels and the warm-up plugin (numba's cache
   filled, as on a machine that ran pinfollow before), the same with an empty numba cache
   (a new machine), and on the plain NumPy path (``PINFOLLOW_NO_JIT=1``); then the time of
   the next runs on that worker (nothing compiled twice: they take the time of a warm run).

Usage: ``python scripts/bench_cluster.py [--runs 16] [--duration 200] [--repeat 2]``
(``pip install 'pinfollow[cluster]'``); ``--sweep-only`` skips part 2.

    python scripts/bench_cluster.py --save docs/bench_cluster.json
    python scripts/bench_cluster.py --runs 32 --duration 400 --sweep-only \
        --save docs/bench_cluster_long.json
    python scripts/bench_cluster.py --from docs/bench_cluster.json [--blocks DIR]

``--save`` writes every timing with the machine, its load average before and after, the
date and the versions (scripts/benchmachine.py); ``--from`` renders docs/performance.md's
blocks from them, each conclusion computed from the timings (scripts/docblocks.py checks
the page). Every worker process it starts is stopped before it exits.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import benchmachine  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "paper_3link.yaml"


@contextlib.contextmanager
def cluster_of(workers: int, env: dict[str, str] | None = None) -> Iterator[str]:
    """A scheduler (in this process) and ``workers`` fresh worker processes; its address."""
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None)
    procs = []
    try:
        with tempfile.TemporaryDirectory() as folder:
            for i in range(workers):
                procs.append(subprocess.Popen(
                    [sys.executable, "-m", "distributed.cli.dask_worker",
                     cluster.scheduler_address, "--nthreads", "1", "--host", "127.0.0.1",
                     "--no-dashboard", "--local-directory", f"{folder}/w{i}"],
                    env={**os.environ, **(env or {})}, cwd=folder, start_new_session=True,
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                ))  # fmt: skip
            with Client(cluster) as client:
                client.wait_for_workers(workers, timeout=300)
            yield cluster.scheduler_address
            for proc in procs:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait(timeout=60)
    finally:
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        cluster.close()


def grid(runs: int) -> dict[str, list[float]]:
    return {"follower.alpha": [5.0 + 2.5 * i for i in range(runs)]}


def sweep_times(args: argparse.Namespace, out: Path) -> dict:
    """Wall times [s] of the sweep on the local pool and on the cluster, alternated."""
    from pinfollow.batch.sweep import run_sweep

    fixed = {"simulation.duration": args.duration}
    local_s, remote_s = [], []
    with cluster_of(2) as address:
        for i in range(args.repeat):
            t0 = time.perf_counter()
            run_sweep(CONFIG, grid(args.runs), fixed=fixed, jobs=2, out=out / f"local{i}",
                      progress=False)  # fmt: skip
            local_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            run_sweep(CONFIG, grid(args.runs), fixed=fixed, scheduler=address,
                      out=out / f"cluster{i}", progress=False)  # fmt: skip
            remote_s.append(time.perf_counter() - t0)
    same = all(
        (out / f"cluster{i}" / "results.csv").read_bytes()
        == (out / "local0" / "results.csv").read_bytes()
        for i in range(args.repeat)
    )
    return {
        "runs": args.runs,
        "duration_s": args.duration,
        "local_s": local_s,
        "cluster_s": remote_s,
        "identical": same,
    }


def first_result(args: argparse.Namespace, label: str, env: dict[str, str], warm: bool) -> dict:
    """One fresh worker: connected, (warm-up plugin,) first run, then two more runs [s]."""
    from distributed import Client

    from pinfollow.batch.cluster import WARM_UP_PLUGIN, WarmUp
    from pinfollow.batch.runinputs import pack
    from pinfollow.batch.sweep import RunSpec, run_one
    from pinfollow.batch.sweep.execute import warm_up

    spec = RunSpec(pack({**_config(args.duration)}, str(CONFIG.parent), carry=True))
    with cluster_of(1, env) as address, Client(address) as client:
        t0 = time.perf_counter()
        if warm:
            client.register_plugin(WarmUp(functools.partial(warm_up, spec)), name=WARM_UP_PLUGIN)
        t_warm = time.perf_counter() - t0
        client.submit(run_one, spec, pure=False).result()
        t_first = time.perf_counter() - t0
        later = []
        for _ in range(2):
            t1 = time.perf_counter()
            client.submit(run_one, spec, pure=False).result()
            later.append(time.perf_counter() - t1)
    return {"label": label, "first_s": t_first, "warm_up_s": t_warm, "next_s": later}


#: The fresh workers of part 2: label → (environment, warm-up plugin, numba cache emptied).
FRESH = {
    "compiled + warm-up, numba cache filled": ({}, True, False),
    "compiled + warm-up, empty numba cache": ({}, True, True),
    "compiled, no warm-up, empty numba cache": ({}, False, True),
    "plain NumPy path (PINFOLLOW_NO_JIT=1)": ({"PINFOLLOW_NO_JIT": "1"}, False, False),
}


def measure(args: argparse.Namespace) -> dict:
    """Parts 1 and (without ``--sweep-only``) 2, with the machine."""
    load_before = benchmachine.load()
    with tempfile.TemporaryDirectory() as tmp:
        saved: dict = {"repeat": args.repeat, "sweep": sweep_times(args, Path(tmp))}
    if not args.sweep_only:
        saved["first_result"] = []
        for label, (env, warm, empty) in FRESH.items():
            with tempfile.TemporaryDirectory() as cache:
                more = {"NUMBA_CACHE_DIR": cache} if empty else {}
                saved["first_result"].append(first_result(args, label, {**env, **more}, warm))
    saved["machine"] = benchmachine.machine(load_before)
    return saved


def sweep_report(saved: dict) -> str:
    """Part 1 as lines of text."""
    sw = saved["sweep"]
    best_local, best_remote = min(sw["local_s"]), min(sw["cluster_s"])
    local_runs = ", ".join(f"{s:.2f}" for s in sw["local_s"])
    remote_runs = ", ".join(f"{s:.2f}" for s in sw["cluster_s"])
    return "\n".join(
        [
            f"sweep of {sw['runs']} runs of paper_3link ({sw['duration_s']:g} s simulated each), "
            f"best of {saved['repeat']}:",
            f"  local pool, --jobs 2:             {best_local:6.2f} s  (runs: {local_runs})",
            f"  cluster, 2 single-thread workers: {best_remote:6.2f} s  (runs: {remote_runs})",
            f"  cluster throughput / local pool:  {best_local / best_remote:.1%}",
            f"  results.csv byte-identical:       {sw['identical']}",
        ]
    )


def first_report(saved: dict) -> str:
    """Part 2 as lines of text."""
    lines = ["time to the first result on a fresh worker (one run as above), from its connection:"]
    for r in saved["first_result"]:
        lines.append(
            f"  {r['label']:40s} first result {r['first_s']:5.2f} s (warm-up {r['warm_up_s']:5.2f} s);"
            f" next runs {r['next_s'][0]:.2f} s, {r['next_s'][1]:.2f} s"
        )
    return "\n".join(lines)


def report(saved: dict) -> str:
    """Everything measured, as lines of text."""
    parts = [sweep_report(saved)]
    if "first_result" in saved:
        parts.append(first_report(saved))
    return "\n".join(parts)


def break_even(compiled: dict, plain: dict) -> float | None:
    """Runs per fresh worker below which the plain path finishes first (None: it never does).

    n runs take ``first + (n - 1) * next`` either way; the plain path is ahead while
    ``(n - 1) * (next_plain - next_compiled) < first_compiled - first_plain``.
    """
    gap = compiled["first_s"] - plain["first_s"]
    per_run = min(plain["next_s"]) - min(compiled["next_s"])
    if gap <= 0:
        return None
    if per_run <= 0:
        return float("inf")
    return 1 + gap / per_run


def blocks(saved: dict) -> dict[str, str]:
    """docs/performance.md's cluster blocks, from a saved run (``--save``)."""
    sw = saved["sweep"]
    best_local, best_remote = min(sw["local_s"]), min(sw["cluster_s"])
    same = "byte-identical" if sw["identical"] else "**not** byte-identical"
    out = {
        "sweep": "```\n"
        + sweep_report(saved)
        + "\n```\n\n"
        + f"On this batch of {best_local:.1f} s the cluster's throughput is "
        f"{best_local / best_remote:.1%} of the local pool's (the cluster took "
        f"{abs(best_remote - best_local):.2f} s {'more' if best_remote > best_local else 'less'});"
        f" the two results.csv are {same}. " + benchmachine.where(saved["machine"])
    }
    if "first_result" in saved:
        by = {r["label"]: r for r in saved["first_result"]}
        filled = by["compiled + warm-up, numba cache filled"]
        cold = by["compiled + warm-up, empty numba cache"]
        plain = by["plain NumPy path (PINFOLLOW_NO_JIT=1)"]
        warm_runs = [t for r in saved["first_result"][:3] for t in r["next_s"]]
        n = break_even(cold, plain)
        if n is None:
            choice = (
                "the plain path never finishes first: the compiled path's first result comes sooner"
            )
        elif n == float("inf"):
            choice = (
                "the plain path is never slower per run here, so it is always the better choice"
            )
        else:
            choice = (
                f"on an empty cache the plain path finishes first when a fresh worker does fewer "
                f"than {n:.0f} such runs"
            )
        out["first_result"] = (
            "```\n"
            + first_report(saved)
            + "\n```\n\n"
            + f"- The warm-up loads the kernels from numba's cache in {filled['warm_up_s']:.2f} s, "
            f"or compiles them in {cold['warm_up_s']:.2f} s on an empty cache; the next runs on "
            f"the worker then take {min(warm_runs):.2f}–{max(warm_runs):.2f} s, as warm runs.\n"
            + f"- The plain NumPy path compiles nothing (first result {plain['first_s']:.2f} s) "
            f"but each run takes {min(plain['next_s']):.2f}–{max(plain['next_s']):.2f} s: "
            f"{choice}.\n\n" + benchmachine.where(saved["machine"])
        )
    return out


def _config(duration: float) -> dict:
    import yaml

    cfg = yaml.safe_load(CONFIG.read_text())
    cfg["simulation"]["duration"] = duration
    return cfg


def main() -> int:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--duration", type=float, default=200.0, help="simulated s per run")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--sweep-only", action="store_true", help="skip the fresh workers' part")
    benchmachine.add_saved_options(parser, "timings")
    args = parser.parse_args()
    if benchmachine.show_saved(args, parser, blocks, report):
        return 0
    saved = measure(args)
    print(report(saved))
    benchmachine.save(args.save, saved)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
