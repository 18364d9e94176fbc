"""Does the disturbance test tell grasps apart, and does it answer to physics?

On planner candidates (generate shards), every candidate is labelled with the disturbance
test at the default settings, at a lower friction and at a higher density. Printed per
gripper: held grasps, robustness quantiles, the largest share of held grasps tied at one
robustness value (within 1 %), the share at the cap; the median robustness at friction 0.5
and 0.2 (over the grasps held at 0.5); and, over the grasps that hold at both densities, the
share whose robustness is lower (or equal) for the heavier object, their median robustness light
and heavy, and the share within the weight difference dW above the light one's (the most the
extra weight adds to any direction's force: pushed against gravity). ``--same-seat`` also
disturbs each held grasp from its held state with less friction, and with more weight.

    python scripts/robustness_study.py /tmp/cands/generate /tmp/cands2/generate --n 100
    python scripts/robustness_study.py /tmp/rs5/generate --n 30 --same-seat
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


def scene_of(g: str, o: str, cfg: Config):
    return build_scene(get_gripper(g), prepare_object(find_object(o), cfg.objects), cfg.simulation)


def label(g: str, o: str, poses, joints, cfg: Config, scene=None):
    scene = scene_of(g, o, cfg) if scene is None else scene
    return label_batch(scene, poses, joints, "label", jobs=1, disturbance=cfg.disturbance)


def label_same_seat(g: str, o: str, poses, joints, cfg: Config, mu: float | None = None,
                    density: float | None = None):
    """Closed and tested at ``cfg``'s settings, then disturbed from the held state with the
    object's friction ``mu`` or its density ``density`` instead: the same grasp, in the same
    seat, with less friction or more weight (mass and inertia, and MuJoCo's constants derived
    from them, as a heavier object's scene has them). One grasp at a time: these are model
    parameters, shared by the slots of a batch."""
    import mujoco

    from mgg.sim.labeller import Labeller
    from mgg.sim.scene import pyramid_scale

    scene = scene_of(g, o, cfg)
    m, b = scene.model, scene.object_body
    geoms = np.flatnonzero(scene.geom_object)
    start = {"friction": m.geom_friction[geoms, 0].copy(), "mass": float(m.body_mass[b]),
             "inertia": m.body_inertia[b].copy()}
    after = dict(start)
    if mu is not None:
        after["friction"] = np.full(len(geoms), mu * pyramid_scale(cfg.simulation))
    if density is not None:
        hm = scene_of(g, o, dataclasses.replace(cfg, objects=dataclasses.replace(cfg.objects, density=density))).model
        after["mass"], after["inertia"] = float(hm.body_mass[b]), hm.body_inertia[b].copy()
    scratch = mujoco.MjData(m)

    def put(v: dict) -> None:
        m.geom_friction[geoms, 0] = v["friction"]
        m.body_mass[b], m.body_inertia[b] = v["mass"], v["inertia"]
        mujoco.mj_setConst(m, scratch)  # the constants MuJoCo derives from the masses

    class SameSeat(Labeller):
        def _start(self, *args, **kwargs):
            put(start)
            self.mass = start["mass"]
            return super()._start(*args, **kwargs)

        def _held(self, *args, **kwargs):
            super()._held(*args, **kwargs)
            put(after)  # from the held state on
            self.mass = after["mass"]  # the onset's momentum is the heavier object's

    try:
        return SameSeat(scene, "label", cfg.disturbance, "mujoco", jobs=1, batch=1).run(poses, joints)
    finally:
        put(start)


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
                    help="also disturb each grasp held at the config's settings from its held "
                         "state (the same seat) at --friction, and at --density; one grasp at a time")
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
               same_seat: tuple[float, float] | None) -> int:
    """Label one pair at every variant and add its figures to ``acc``; the number held."""
    scenes = {k: scene_of(g, o, c) for k, c in variants.items()}
    rs = {k: label(g, o, poses, joints, c, scenes[k]) for k, c in variants.items()}
    held = rs["base"].status == "held"
    # what the extra weight can add to a direction's force at most (pushed against gravity)
    b = scenes["base"].object_body
    gain = float(scenes["heavy"].model.body_mass[b] - scenes["base"].model.body_mass[b]) * \
        variants["base"].simulation.gravity
    acc["base"].append(rs["base"].robustness[held])
    acc["low_mu"].append(rs["low_mu"].robustness[held])
    if same_seat is not None:
        mu, density = same_seat
        for key, kw in (("same_seat", {"mu": mu}), ("same_seat_heavy", {"density": density})):
            seat = label_same_seat(g, o, poses, joints, variants["base"], **kw)
            if not np.array_equal(seat.status, rs["base"].status):  # the same test up to the hold
                raise SystemExit(f"robustness_study: error: {g}/{o}: the same-seat run's statuses "
                                 "differ from the reference run's")
            acc[key].append(np.stack([rs["base"].robustness[held], seat.robustness[held],
                                      np.full(int(held.sum()), gain)], axis=1))
    both = held & (rs["heavy"].status == "held")
    acc["heavy_both"].append(rs["heavy"].robustness[both])
    acc["light_both"].append(rs["base"].robustness[both])
    acc["gain_both"].append(np.full(int(both.sum()), gain))
    acc["heavy_dirs"].append(rs["heavy"].disturbance[both])
    acc["light_dirs"].append(rs["base"].disturbance[both])
    return int(held.sum())


def print_table(per: dict[str, dict[str, list]], base: Config, args: argparse.Namespace) -> None:
    cap = base.disturbance.cap
    print(f"\nrobustness [N] of held grasps (cap {cap:g} N); friction 0.5 -> {args.friction}; "
          f"density {base.objects.density:g} -> {args.density:g} kg/m^3")
    print(f"{'gripper':10s} {'held':>5s} {'p10':>6s} {'p50':>6s} {'p90':>6s} {'max tie %':>9s} "
          f"{'at cap %':>8s} {'p50 mu .5':>9s} {'p50 mu lo':>9s} {'both held':>9s} {'heavier lower %':>15s} "
          f"{'p50 light':>9s} {'p50 heavy':>9s} {'<= light + dW %':>15s}")
    for g in gripper_order(per):
        a = {k: np.concatenate(v) for k, v in per[g].items() if not k.startswith("same_seat")}
        r = a["base"]
        if r.size == 0:
            print(f"{g:10s} {0:5d}")
            continue
        q = np.quantile(r, (0.1, 0.5, 0.9))
        both = a["heavy_both"].size
        lower = np.mean(a["heavy_both"] <= a["light_both"] + 1e-9) * 100 if both else float("nan")
        within = (np.mean(a["heavy_both"] <= a["light_both"] + a["gain_both"] + 1e-9) * 100 if both
                  else float("nan"))
        m_light, m_heavy = ((np.median(a["light_both"]), np.median(a["heavy_both"])) if both
                            else (float("nan"), float("nan")))
        print(f"{g:10s} {r.size:5d} {q[0]:6.1f} {q[1]:6.1f} {q[2]:6.1f} {tie_share(r):9.1f} "
              f"{100 * np.mean(r >= cap * (1 - 1e-6)):8.1f} {np.median(r):9.1f} "
              f"{np.median(a['low_mu']):9.1f} {both:9d} {lower:15.1f} {m_light:9.1f} {m_heavy:9.1f} {within:15.1f}")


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


def print_same_seat(per: dict[str, dict[str, list]], base: Config, args: argparse.Namespace) -> None:
    print(f"\nthe same seat (held at friction {base.objects.friction:g} and {base.objects.density:g} "
          f"kg/m^3, disturbed from the held state at friction {args.friction:g}, then at "
          f"{args.density:g} kg/m^3): grasps, median robustness, the share that resists less")
    for g in gripper_order(per):
        cols = []
        for key in ("same_seat", "same_seat_heavy"):
            r = np.concatenate(per[g][key]) if per[g][key] else np.zeros((0, 2))
            if not len(r):
                continue
            less = 100 * np.mean(r[:, 1] < r[:, 0] - 1e-9)
            cols.append(f"{np.median(r[:, 0]):7.1f} -> {np.median(r[:, 1]):6.1f}  lower {less:5.1f} %")
            if key == "same_seat_heavy":
                cols[-1] += f", <= light + dW {100 * np.mean(r[:, 1] <= r[:, 0] + r[:, 2] + 1e-9):5.1f} %"
        if cols:
            print(f"{g:10s} {len(np.concatenate(per[g]['same_seat'])):5d}   " + "   |".join(cols))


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
                                                     "heavy_dirs", "light_dirs", "gain_both",
                                                     "same_seat", "same_seat_heavy")})
            held = study_pair(g, o, poses, joints, variants, acc,
                              (args.friction, args.density) if args.same_seat else None)
            print(f"  {g}/{o}: {len(poses)} candidates, {held} held, "
                  f"{time.process_time() - c0:.1f} cpu-s", flush=True)
    print_table(per, base, args)
    print_directions(per)
    if args.same_seat:
        print_same_seat(per, base, args)


if __name__ == "__main__":
    main()
