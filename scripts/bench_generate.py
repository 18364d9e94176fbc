"""Benchmark of the generate stage's planner: candidates per CPU-second, stage split, quality.

Each (object, gripper) pair is planned in its own subprocess on one core (BLAS threads pinned
to 1), with the object prepared (or loaded from the cache) and the planner built before the
clock starts. One row per pair and code version:

* ``cand/CPU-s``: candidates per CPU-second of ``plan()`` (``time.process_time``), and
  ``setup``: the CPU seconds of building the planner for the pair and loading its compiled
  kernels (paid once per pair);
* the stage split of the plan's time: annealing, closing (auto-grasp, exact and MuJoCo
  checks), scoring (energy and epsilon), de-duplication, in percent;
* ``evals/cand``: annealing evaluations per kept candidate;
* contact energy after closing of the kept candidates: 10 %, 50 % and 90 % quantiles; the
  share with epsilon > 0.

``--baseline DIR`` runs every pair a second time with the package imported from DIR (a git
worktree of an earlier commit: ``git worktree add /tmp/planner0 <commit>``), alternating with
the current code, and prints the ratio of the candidates per CPU-second, so that before and
after come from the same run on the same (shared, noisy) machine. ``--numpy`` adds a row of the
current code with its compiled kernels turned off (``MGG_NUMBA=0``: the NumPy code, what an
install without the ``fast`` extra runs); the header says which kernels ``now`` used. ``CPU s``
is the plan's CPU time, so ``-n 8000`` measures the per-pair budget (minutes a pair: run it
by hand, never in CI).

It ends with each pair's figures against the targets that apply to it: candidates per CPU-second
(Barrett on the mug 120, Franka, Shadow and Allegro on the mug 60), with ``-n 8000`` the CPU
seconds of the 8,000 (150 for those four hands on the mug and the cube, 300 for every other
pair) and the Barrett's median energy after closing (18 on the mug, 14 on the cube).

    python scripts/bench_generate.py                                  # 4 hands x mug, cube
    python scripts/bench_generate.py --grippers franka --objects mug -n 8000
    python scripts/bench_generate.py --baseline /tmp/planner0 --numpy
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

STAGES = (("anneal_s", "anneal"), ("autograsp_s", "close"), ("score_s", "score"), ("dedup_s", "dedup"))


def measure(gripper_name: str, object_id: str, n: int, seed: int, chains: int | None,
            steps: int | None) -> dict:
    """Plan n candidates of one pair in this process; the figures as a dict."""
    import mgg
    from mgg.config import load_config, override
    from mgg.grippers.registry import get_gripper
    from mgg.objects.loaders import find_object
    from mgg.objects.prepare import prepare_object
    from mgg.planner.planner import GraspPlanner
    from mgg.seeding import derive_seed

    cfg = override(load_config(None), planner__chains=chains, planner__steps=steps)
    obj = prepare_object(find_object(object_id), cfg.objects)
    gripper = get_gripper(gripper_name)
    t0 = time.process_time()
    planner = GraspPlanner(gripper, obj, cfg.planner)
    if hasattr(planner, "warm_up"):  # the compiled kernels: compiled or loaded, before the clock
        planner.warm_up()
    setup = time.process_time() - t0
    rng = np.random.default_rng(derive_seed(seed, "generate", obj.id, gripper.name))
    t0, w0 = time.process_time(), time.perf_counter()
    cand = planner.plan(n, rng)
    cpu, wall = time.process_time() - t0, time.perf_counter() - w0
    s = cand.stats
    stage_total = sum(float(s.get(k, 0.0)) for k, _ in STAGES) or 1.0
    e = np.asarray(cand["energy"], dtype=float)
    q = np.quantile(e, [0.1, 0.5, 0.9]).tolist() if len(e) else [float("nan")] * 3
    try:
        from mgg.planner.kernels import BACKEND as backend
    except ImportError:  # code from before the kernels
        backend = "numpy"
    return {"package": str(Path(mgg.__file__).resolve().parent), "backend": backend,
            "gripper": gripper_name, "object": object_id, "parts": len(obj.parts),
            "faces": len(obj.mesh.faces), "n": len(cand), "cpu": cpu, "wall": wall, "setup": setup,
            "split": {lab: float(s.get(k, 0.0)) / stage_total for k, lab in STAGES},
            "evals_per_cand": s["evaluations"] / max(len(cand), 1), "rounds": s["rounds"],
            "chains": s["chains"], "energy_q": q,
            "eps_pos": float(np.mean(cand["epsilon"] > 0)) if len(cand) else float("nan")}


def run_worker(tree: Path | None, args, gripper: str, obj: str, numpy_only: bool = False) -> dict:
    """One measurement in a fresh interpreter; ``tree``: import mgg from there (a worktree);
    ``numpy_only``: with the compiled kernels turned off."""
    env = dict(os.environ)
    if numpy_only:
        env["MGG_NUMBA"] = "0"
    if tree is not None:
        env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [sys.executable, __file__, "--worker", gripper, obj, "-n", str(args.n), "--seed", str(args.seed)]
    if args.chains:
        cmd += ["--chains", str(args.chains)]
    if args.steps:
        cmd += ["--steps", str(args.steps)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"bench_generate: error: {gripper} on {obj} ({tree or 'this tree'}) failed:\n"
                         f"{out.stderr[-2000:]}")
    res = json.loads(out.stdout.strip().splitlines()[-1])
    want = (tree if tree is not None else Path(__file__).resolve().parent.parent) / "mgg"
    if Path(res["package"]) != want.resolve():
        raise SystemExit(f"bench_generate: error: the worker imported mgg from {res['package']}, not {want}")
    return res


#: the planner's targets: candidates per CPU-second (pairs), the CPU seconds of 8,000 candidates
#: (the four hands on these objects; every other pair), the median energy after closing (pairs)
RATE_TARGETS = {("barrett", "mug"): 120.0, ("franka", "mug"): 60.0, ("shadow", "mug"): 60.0,
                ("allegro", "mug"): 60.0}
BUDGET_N = 8000
FAST_HANDS, FAST_OBJECTS = ("barrett", "franka", "shadow", "allegro"), ("mug", "cube_5cm")
FAST_BUDGET, BUDGET = 150.0, 300.0
ENERGY_TARGETS = {("barrett", "mug"): 18.0, ("barrett", "cube_5cm"): 14.0}


def targets(r: dict, requested: int) -> list[str]:
    """The figures of one pair (the current code's row) against the targets that apply to it."""
    g, o = r["gripper"], r["object"]
    out = []
    if r["n"] < requested:
        out.append(f"reached {r['n']} of {requested} candidates")
    rate = r["n"] / r["cpu"]
    if (g, o) in RATE_TARGETS:
        t = RATE_TARGETS[g, o]
        out.append(f"{rate:.1f} candidates per CPU-s {'>=' if rate >= t else '<'} {t:.0f}")
    if requested >= BUDGET_N:
        t = FAST_BUDGET if g in FAST_HANDS and o in FAST_OBJECTS else BUDGET
        ok = r["n"] >= BUDGET_N and r["cpu"] <= t
        out.append(f"{r['n']} candidates in {r['cpu']:.0f} CPU-s: {'within' if ok else 'not within'} "
                   f"{BUDGET_N} in {t:.0f}")
    if (g, o) in ENERGY_TARGETS:
        t, e = ENERGY_TARGETS[g, o], r["energy_q"][1]
        out.append(f"energy p50 {e:.1f} {'<=' if e <= t else '>'} {t:.0f}")
    return out


HEADER = (f"{'object':<13} {'gripper':<9} {'code':<6} {'N':>5} {'cand/CPU-s':>10} {'setup':>6} "
          f"{'anneal':>6} {'close':>6} {'score':>6} {'dedup':>6} {'evals/cand':>10} "
          f"{'E p10':>6} {'E p50':>6} {'E p90':>6} {'eps>0':>6} {'CPU s':>6}")


def row(r: dict, code: str) -> str:
    sp = r["split"]
    q = r["energy_q"]
    wall = f"  (wall {r['wall']:.0f} s)" if r["wall"] > 1.3 * r["cpu"] else ""
    return (f"{r['object']:<13} {r['gripper']:<9} {code:<6} {r['n']:>5} {r['n'] / r['cpu']:>10.1f} "
            f"{r['setup']:>6.1f} {sp['anneal']:>6.0%} {sp['close']:>6.0%} {sp['score']:>6.0%} "
            f"{sp['dedup']:>6.0%} {r['evals_per_cand']:>10.0f} {q[0]:>6.1f} {q[1]:>6.1f} {q[2]:>6.1f} "
            f"{r['eps_pos']:>6.1%} {r['cpu']:>6.1f}{wall}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grippers", default="barrett,franka,shadow,allegro")
    ap.add_argument("--objects", default="mug,cube_5cm", help="built-in object ids")
    ap.add_argument("-n", type=int, default=1000, help="candidates per pair")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="a source tree (git worktree) of the code to compare against")
    ap.add_argument("--numpy", action="store_true",
                    help="also run the current code without its compiled kernels (MGG_NUMBA=0)")
    ap.add_argument("--chains", type=int, default=None, help="planner.chains (default: config)")
    ap.add_argument("--steps", type=int, default=None, help="planner.steps (default: config)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--worker", nargs=2, metavar=("GRIPPER", "OBJECT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(measure(*args.worker, args.n, args.seed, args.chains, args.steps)))
        return
    if args.baseline is not None and not (args.baseline / "mgg" / "__init__.py").is_file():
        raise SystemExit(f"bench_generate: error: --baseline {args.baseline} holds no mgg package; "
                         "make one with `git worktree add /tmp/planner0 <commit>`")
    header = True
    verdicts = []
    for obj in [o for o in args.objects.split(",") if o]:
        for g in [g for g in args.grippers.split(",") if g]:
            after = run_worker(None, args, g, obj)
            if header:
                print(f"{args.n} candidates per pair, seed {args.seed}, one core, CPU seconds "
                      f"(process_time); split: share of the plan's stage time; now: "
                      f"{after['backend']} kernels")
                print(HEADER)
                header = False
            rows = [("now", after)]
            if args.numpy:
                rows.insert(0, ("numpy", run_worker(None, args, g, obj, numpy_only=True)))
            before = run_worker(args.baseline, args, g, obj) if args.baseline is not None else None
            if before is not None:
                print(row(before, "before"))
            for code, r in rows:
                line = row(r, code)
                if before is not None:
                    line += f"  x{(r['n'] / r['cpu']) / (before['n'] / before['cpu']):.2f}"
                print(line, flush=True)
            verdicts += [f"{obj} {g}: {v}" for v in targets(after, args.n)]
    if verdicts:
        print("targets:")
        for v in verdicts:
            print("  " + v)


if __name__ == "__main__":
    main()
