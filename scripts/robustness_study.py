"""Does the disturbance test tell grasps apart, and does it answer to physics?

On planner candidates (generate shards), every candidate is labelled with the disturbance
test at the default settings, at a lower friction and at a higher density. Printed per
gripper: held grasps, robustness quantiles, the largest share of held grasps tied at one
robustness value (within 1 %), the share at the cap; the median robustness at friction 0.5
and 0.2 (over the grasps held at 0.5); and, over the grasps that hold at both densities, the
share whose robustness is lower (or equal) for the heavier object and their median robustness
light and heavy.

    python scripts/robustness_study.py /tmp/cands/generate /tmp/cands2/generate --n 100
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
from label_study import checked, parse_sets  # this script's folder is on the path

from mgg.config import Config
from mgg.grippers.registry import get_gripper, gripper_order
from mgg.io.shards import read_shard
from mgg.objects.loaders import find_object
from mgg.objects.prepare import prepare_object
from mgg.report.stats import tie_share
from mgg.sim.labeller import PALM_DIRECTIONS, label_batch
from mgg.sim.scene import build_scene


def label(g: str, o: str, poses, joints, cfg: Config):
    obj = prepare_object(find_object(o), cfg.objects)
    scene = build_scene(get_gripper(g), obj, cfg.simulation)
    return label_batch(scene, poses, joints, "label", jobs=1, disturbance=cfg.disturbance)


def label_same_seat(g: str, o: str, poses, joints, cfg: Config, mu: float):
    """Closed and tested at the config's friction, then disturbed at friction ``mu`` from the
    held state: the same grasp, in the same seat, with less friction. One grasp at a time (the
    object's friction is a model parameter, shared by the slots of a batch)."""
    from mgg.sim.labeller import Labeller
    from mgg.sim.scene import pyramid_scale

    obj = prepare_object(find_object(o), cfg.objects)
    scene = build_scene(get_gripper(g), obj, cfg.simulation)
    geoms = np.flatnonzero(scene.geom_object)
    start = scene.model.geom_friction[geoms, 0].copy()
    low = mu * pyramid_scale(cfg.simulation)

    class SameSeat(Labeller):
        def _start(self, *args, **kwargs):
            self.scene.model.geom_friction[geoms, 0] = start
            return super()._start(*args, **kwargs)

        def _held(self, *args, **kwargs):
            super()._held(*args, **kwargs)
            self.scene.model.geom_friction[geoms, 0] = low  # from the held state on

    try:
        return SameSeat(scene, "label", cfg.disturbance, "mujoco", jobs=1, batch=1).run(poses, joints)
    finally:
        scene.model.geom_friction[geoms, 0] = start


def parse_args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("generate_dirs", type=Path, nargs="+")
    ap.add_argument("--n", type=int, default=100, help="candidates per pair")
    ap.add_argument("--friction", type=float, default=0.2)
    ap.add_argument("--density", type=float, default=1000.0)
    ap.add_argument("--contact-mass", type=float, default=None,
                    help="simulation.contact_mass [kg] (default: the config's; 0: off)")
    ap.add_argument("--rate", type=float, default=None,
                    help="disturbance.rate [N/s] (default: the config's)")
    ap.add_argument("--cap", type=float, default=None,
                    help="disturbance.cap [N] (default: the config's)")
    ap.add_argument("--onset-momentum", type=float, default=None,
                    help="disturbance.onset_momentum [N s] (default: the config's)")
    ap.add_argument("--onset", choices=["momentum", "seen"], default=None,
                    help="disturbance.onset (default: the config's)")
    ap.add_argument("--same-seat", action="store_true",
                    help="also disturb each grasp held at the config's friction at --friction "
                         "from its held state (the same seat), one grasp at a time")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a simulation setting for every run, e.g. --set steady_time=0; repeatable")
    return ap.parse_args()


def base_config(args: argparse.Namespace) -> Config:
    """The reference settings: the defaults with the options given."""
    base = Config()
    if args.set:
        base = dataclasses.replace(base, simulation=dataclasses.replace(base.simulation,
                                                                        **parse_sets(args.set)))
    given = {k: getattr(args, k) for k in ("rate", "cap", "onset_momentum", "onset")}
    base = dataclasses.replace(base, disturbance=dataclasses.replace(
        base.disturbance, **{k: v for k, v in given.items() if v is not None}))
    if args.contact_mass is not None:
        base = dataclasses.replace(base, simulation=dataclasses.replace(base.simulation,
                                                                        contact_mass=args.contact_mass))
    return checked(base, "robustness_study")


def study_pair(g: str, o: str, poses, joints, variants: dict[str, Config], acc: dict[str, list],
               same_seat: float | None) -> int:
    """Label one pair at every variant and add its figures to ``acc``; the number held."""
    rs = {k: label(g, o, poses, joints, c) for k, c in variants.items()}
    held = rs["base"].status == "held"
    acc["base"].append(rs["base"].robustness[held])
    acc["low_mu"].append(rs["low_mu"].robustness[held])
    if same_seat is not None:
        seat = label_same_seat(g, o, poses, joints, variants["base"], same_seat)
        if not np.array_equal(seat.status, rs["base"].status):  # the same test up to the hold
            raise SystemExit(f"robustness_study: error: {g}/{o}: the same-seat run's statuses "
                             "differ from the reference run's")
        acc["same_seat"].append(np.stack([rs["base"].robustness[held], seat.robustness[held]], axis=1))
    both = held & (rs["heavy"].status == "held")
    acc["heavy_both"].append(rs["heavy"].robustness[both])
    acc["light_both"].append(rs["base"].robustness[both])
    acc["heavy_dirs"].append(rs["heavy"].disturbance[both])
    acc["light_dirs"].append(rs["base"].disturbance[both])
    return int(held.sum())


def print_table(per: dict[str, dict[str, list]], base: Config, args: argparse.Namespace) -> None:
    cap = base.disturbance.cap
    print(f"\nrobustness [N] of held grasps (cap {cap:g} N); friction 0.5 -> {args.friction}; "
          f"density {base.objects.density:g} -> {args.density:g} kg/m^3")
    print(f"{'gripper':10s} {'held':>5s} {'p10':>6s} {'p50':>6s} {'p90':>6s} {'max tie %':>9s} "
          f"{'at cap %':>8s} {'p50 mu .5':>9s} {'p50 mu lo':>9s} {'both held':>9s} {'heavier lower %':>15s} "
          f"{'p50 light':>9s} {'p50 heavy':>9s}")
    for g in gripper_order(per):
        a = {k: np.concatenate(v) for k, v in per[g].items() if k != "same_seat"}
        r = a["base"]
        if r.size == 0:
            print(f"{g:10s} {0:5d}")
            continue
        q = np.quantile(r, (0.1, 0.5, 0.9))
        both = a["heavy_both"].size
        lower = np.mean(a["heavy_both"] <= a["light_both"] + 1e-9) * 100 if both else float("nan")
        m_light, m_heavy = ((np.median(a["light_both"]), np.median(a["heavy_both"])) if both
                            else (float("nan"), float("nan")))
        print(f"{g:10s} {r.size:5d} {q[0]:6.1f} {q[1]:6.1f} {q[2]:6.1f} {tie_share(r):9.1f} "
              f"{100 * np.mean(r >= cap * (1 - 1e-6)):8.1f} {np.median(r):9.1f} "
              f"{np.median(a['low_mu']):9.1f} {both:9d} {lower:15.1f} {m_light:9.1f} {m_heavy:9.1f}")


def print_directions(per: dict[str, dict[str, list]]) -> None:
    """Per direction of the push (palm frame; +z from the palm toward the object, along gravity
    in the fall-off test): the share of grasps held at both densities whose heavier object
    resists less or equal, and the median force of each."""
    names = [("+" if v[np.flatnonzero(v)[0]] > 0 else "-") + "xyz"[np.flatnonzero(v)[0]]
             for v in PALM_DIRECTIONS]
    print("\nper direction (held at both densities): heavier lower %, median light / heavy [N]")
    print(f"{'gripper':10s} " + " ".join(f"{n:>18s}" for n in names))
    for g in gripper_order(per):
        hd, ld = np.concatenate(per[g]["heavy_dirs"]), np.concatenate(per[g]["light_dirs"])
        if not len(hd):
            continue
        low = 100 * np.mean(hd <= ld + 1e-9, axis=0)
        ml, mh = np.median(ld, axis=0), np.median(hd, axis=0)
        print(f"{g:10s} " + " ".join(f"{low[k]:5.1f} {ml[k]:5.1f}/{mh[k]:5.1f}" for k in range(len(names))))


def print_same_seat(per: dict[str, dict[str, list]], base: Config, mu: float) -> None:
    print(f"\nthe same seat (held at friction {base.objects.friction:g}, disturbed at {mu:g} from the "
          "held state): grasps, median robustness, the share that resists less")
    for g in gripper_order(per):
        if not per[g]["same_seat"]:
            continue
        r = np.concatenate(per[g]["same_seat"])
        less = 100 * np.mean(r[:, 1] < r[:, 0] - 1e-9) if len(r) else float("nan")
        print(f"{g:10s} {len(r):5d} {np.median(r[:, 0]):7.1f} -> {np.median(r[:, 1]):6.1f}  lower {less:5.1f} %")


def main() -> None:
    args = parse_args()
    base = base_config(args)
    variants = {"base": base,
                "low_mu": dataclasses.replace(base, objects=dataclasses.replace(base.objects, friction=args.friction)),
                "heavy": dataclasses.replace(base, objects=dataclasses.replace(base.objects, density=args.density))}
    per: dict[str, dict[str, list]] = {}
    for root in args.generate_dirs:
        for p in sorted(root.glob("*/*.h5")):
            d = read_shard(p)
            g, o = d.gripper, d.object_id
            poses, joints = d.grasps["pose"][:args.n], d.grasps["joints"][:args.n]
            c0 = time.process_time()
            acc = per.setdefault(g, {k: [] for k in ("base", "low_mu", "heavy_both", "light_both",
                                                     "heavy_dirs", "light_dirs", "same_seat")})
            held = study_pair(g, o, poses, joints, variants, acc,
                              args.friction if args.same_seat else None)
            print(f"  {g}/{o}: {len(poses)} candidates, {held} held, "
                  f"{time.process_time() - c0:.1f} cpu-s", flush=True)
    print_table(per, base, args)
    print_directions(per)
    if args.same_seat:
        print_same_seat(per, base, args.friction)


if __name__ == "__main__":
    main()
