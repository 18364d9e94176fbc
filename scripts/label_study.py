"""How the labels depend on the simulator's numerical settings, measured on planner candidates.

For each generate shard given (a run's ``generate/`` folder or shard files), every candidate
is labelled (fall-off test only) with the reference settings and with each variant; the
script prints, per variant and pair, the share of held / not-held verdicts that agree with
the reference and the share of identical statuses, and the CPU seconds. With ``--densities``
it also sweeps the object's density and counts the grasps that hold at a density where they
fell at a lower one (physics says a heavier object never holds better).

    python scripts/label_study.py /tmp/cands/generate --grippers franka,robotiq3f,shadow \\
        --objects mug,can --variants half_dt,pyramidal,full_length,check_1 --densities
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from mgg.config import Config
from mgg.errors import ConfigError
from mgg.grippers.registry import get_gripper
from mgg.io.shards import read_shard
from mgg.objects.loaders import find_object
from mgg.objects.prepare import prepare_object
from mgg.sim.labeller import label_batch
from mgg.sim.scene import build_scene

#: variant name -> simulation settings changed from the reference
VARIANTS = {
    "half_dt": {"timestep": 0.001},
    "dt_0.5ms": {"timestep": 0.0005},
    "pyramidal": {"cone": "pyramidal"},  # mgg's pyramid: it contains the elliptic cone
    "pyramidal_inscribed": {"cone": "pyramidal", "pyramid_friction": "inscribed"},  # MuJoCo's own
    "full_length": {"rest_time": 0.0, "steady_time": 0.0},
    "rest_only": {"steady_time": 0.0},
    "joint_band_2mrad": {"steady_joint_band": 0.002},
    "check_1": {"check_every": 1},
    "check_2": {"check_every": 2},
    "check_5": {"check_every": 5},
    "check_10": {"check_every": 10},
    "check_50": {"check_every": 50},
    "noslip_0": {"noslip_iterations": 0},
    "noslip_5": {"noslip_iterations": 5},
    "dt_4ms": {"timestep": 0.004, "settle_time": 0.02},
    "no_multiccd": {"multiccd": False},
    "iter_30": {"iterations": 30},
    "cheap": {"timestep": 0.004, "multiccd": False, "iterations": 30},
    "mass_stiffness": {"contact_mass": 0.0},  # contacts as stiff in acceleration for every mass
}
DENSITIES = (100.0, 300.0, 1000.0, 3000.0, 10000.0, 30000.0, 100000.0)


def label(gripper, obj_id: str, poses, joints, cfg: Config, jobs: int, density: float | None = None):
    """(statuses, fall times, CPU seconds) of the candidates under ``cfg``."""
    ocfg = cfg.objects if density is None else dataclasses.replace(cfg.objects, density=density)
    obj = prepare_object(find_object(obj_id), ocfg)
    scene = build_scene(gripper, obj, cfg.simulation)
    c0 = time.process_time()
    r = label_batch(scene, poses, joints, "label", jobs=jobs, disturbance=None)
    return r.status.astype(str), r.fall_time, time.process_time() - c0


def parse_sets(items: list[str]) -> dict:
    """``KEY=VALUE`` strings -> simulation settings, each value of its field's type."""
    fields = {f.name: f for f in dataclasses.fields(Config().simulation)}
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        if key not in fields:
            raise SystemExit(f"label_study: unknown simulation setting {key!r}")
        default = getattr(Config().simulation, key)
        out[key] = (value.lower() in ("1", "true", "yes")) if isinstance(default, bool) else type(default)(value)
    return out


def checked(cfg: Config, script: str) -> Config:
    """``cfg`` validated as a config file would be: a bad value is one line and exit 1."""
    try:
        return cfg.validate()
    except ConfigError as e:
        raise SystemExit(f"{script}: {e}") from None


def print_by_quality(flips: np.ndarray, epsilon: np.ndarray, energy: np.ndarray) -> None:
    """One line: the flips among force-closure grasps and the others, and per energy quartile."""
    fc = epsilon > 0
    parts = [f"eps>0 {flips[fc].sum()}/{fc.sum()}", f"eps=0 {flips[~fc].sum()}/{(~fc).sum()}"]
    quartile = np.searchsorted(np.quantile(energy, [0.25, 0.5, 0.75]), energy, side="left")
    counts = [f"{flips[quartile == q].sum()}/{(quartile == q).sum()}" for q in range(4)]
    print(f"    flips by quality: {', '.join(parts)}; by energy quartile {' '.join(counts)}")


def check_inputs(args: argparse.Namespace, variants: list[str]) -> None:
    """One line and exit 1 for an unknown variant or a folder without the pairs' shards."""
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"label_study: unknown variant {unknown[0]!r}; known: {', '.join(VARIANTS)}")
    pairs = [(g, o) for g in args.grippers.split(",") for o in args.objects.split(",")]
    if not any((args.generate_dir / g / f"{o}.h5").is_file() for g, o in pairs):
        raise SystemExit(f"label_study: no generate shards for {args.grippers} x {args.objects} under "
                         f"{args.generate_dir} (give a run's generate/ folder)")


def shards(root: Path, grippers: list[str], objects: list[str]):
    for g in grippers:
        for o in objects:
            p = root / g / f"{o}.h5"
            if p.is_file():
                yield g, o, read_shard(p)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("generate_dir", type=Path)
    ap.add_argument("--grippers", default="franka,robotiq3f,shadow")
    ap.add_argument("--objects", default="mug,can")
    ap.add_argument("--variants", default="half_dt,pyramidal,full_length")
    ap.add_argument("--densities", action="store_true", help="also sweep the object's density")
    ap.add_argument("--n", type=int, default=0, help="candidates per pair (0: all)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a simulation setting of the reference (and so of every variant), "
                         "e.g. --set noslip_iterations=4; repeatable")
    ap.add_argument("--flips", action="store_true",
                    help="print the fall times of the grasps whose held / not-held verdict flips")
    ap.add_argument("--by-quality", action="store_true",
                    help="also count each variant's flips by the planner's quality: force closure "
                         "(epsilon > 0) or not, and energy quartile (lowest first)")
    args = ap.parse_args()
    cfg = Config()
    if args.set:
        cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, **parse_sets(args.set)))
    cfg = checked(cfg, "label_study")
    variants = [v for v in args.variants.split(",") if v]
    check_inputs(args, variants)
    total = {v: [0, 0, 0] for v in variants}  # grasps, held agree, status agree
    print(f"{'pair':18s} {'variant':12s} {'n':>4s} {'held ref':>8s} {'held var':>8s} "
          f"{'held/not agree':>14s} {'status agree':>12s} {'cpu ref':>8s} {'cpu var':>8s}")
    sweep_rows = []
    for g, o, d in shards(args.generate_dir, args.grippers.split(","), args.objects.split(",")):
        n = min(args.n or d.num_grasps, d.num_grasps)
        poses, joints = d.grasps["pose"][:n], d.grasps["joints"][:n]
        gripper = get_gripper(g)
        ref, ft_ref, c_ref = label(gripper, o, poses, joints, cfg, args.jobs)
        for v in variants:
            vcfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, **VARIANTS[v]))
            st, ft_v, c_v = label(gripper, o, poses, joints, vcfg, args.jobs)
            flips = (ref == "held") != (st == "held")
            held_agree = n - int(flips.sum())
            same = int(np.sum(ref == st))
            t = total[v]
            t[0] += n
            t[1] += held_agree
            t[2] += same
            print(f"{g + '/' + o:18s} {v:12s} {n:4d} {np.mean(ref == 'held'):8.1%} "
                  f"{np.mean(st == 'held'):8.1%} {held_agree / n:14.1%} {same / n:12.1%} "
                  f"{c_ref:8.1f} {c_v:8.1f}", flush=True)
            if args.by_quality:
                print_by_quality(flips, d.grasps["epsilon"][:n], d.grasps["energy"][:n])
            if args.flips:
                for i in np.flatnonzero(flips):
                    print(f"    flip row {i}: reference {ref[i]} {ft_ref[i]:.3f} s, "
                          f"{v} {st[i]} {ft_v[i]:.3f} s")
        if args.densities:
            held = np.array([label(gripper, o, poses, joints, cfg, args.jobs, rho)[0] == "held"
                             for rho in DENSITIES])
            # a grasp that holds at a density where it fell at a lower one
            fell_before = np.logical_or.accumulate(~held, axis=0)
            bad = np.any(held[1:] & fell_before[:-1], axis=0)
            sweep_rows.append((f"{g}/{o}", n, held.mean(axis=1), int(bad.sum())))
    print("\ntotal over pairs: variant, grasps, held/not-held agreement, identical statuses")
    for v, (n, ha, sa) in total.items():
        if n:
            print(f"  {v:12s} {n:5d} {ha / n:7.2%} {sa / n:7.2%}")
    if sweep_rows:
        print("\ndensity sweep [kg/m^3]: held share per density; grasps held at a density where "
              "they fell at a lower one")
        print(f"{'pair':18s} {'n':>4s} " + " ".join(f"{int(r):>7d}" for r in DENSITIES) + "  violations")
        for name, n, rates, bad in sweep_rows:
            print(f"{name:18s} {n:4d} " + " ".join(f"{x:7.0%}" for x in rates) + f"  {bad} ({bad / n:.1%})")


if __name__ == "__main__":
    main()
