"""Self-transfer: a gripper's own successful grasps, re-closed from its open pose, hold?

For each generate shard (gripper, object): the candidates are labelled (label controller,
fall-off test only); the held ones are moved to the same gripper through the palm frame
(the identity) and labelled with the transfer controller (start open, each hold joint stops
where its finger touches, squeeze joints drive on). Printed per gripper: successful source
grasps, the share that hold again, and how the others ended.

    python scripts/self_transfer.py /tmp/cands/generate /tmp/cands2/generate --n 100
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from mgg.config import Config
from mgg.grippers.registry import get_gripper, gripper_order
from mgg.io.shards import read_shard
from mgg.objects.loaders import find_object
from mgg.objects.prepare import prepare_object
from mgg.sim.labeller import label_batch
from mgg.sim.scene import build_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("generate_dirs", type=Path, nargs="+")
    ap.add_argument("--n", type=int, default=100, help="candidates per pair")
    args = ap.parse_args()
    cfg = Config()
    per: dict[str, list] = {}
    for root in args.generate_dirs:
        for p in sorted(root.glob("*/*.h5")):
            d = read_shard(p)
            g = get_gripper(d.gripper)
            scene = build_scene(g, prepare_object(find_object(d.object_id), cfg.objects), cfg.simulation)
            poses, joints = d.grasps["pose"][:args.n], d.grasps["joints"][:args.n]
            src = label_batch(scene, poses, joints, "label")
            held = src.status == "held"
            # a grasp moved to its own gripper keeps its pre-shape joints (no closing target)
            out = label_batch(scene, poses[held], joints[held], "transfer")
            per.setdefault(d.gripper, []).append((int(held.sum()), out.status.astype(str)))
            print(f"  {d.gripper}/{d.object_id}: {held.sum()} held of {len(poses)}, "
                  f"{np.mean(out.status == 'held') if held.any() else float('nan'):.2f} hold again",
                  flush=True)
    print(f"\n{'gripper':10s} {'source held':>11s} {'hold again':>10s} {'of reachable':>12s}  others")
    for g in gripper_order(per):
        n = sum(h for h, _ in per[g])
        st = np.concatenate([s for _, s in per[g]]) if n else np.zeros(0, dtype=str)
        rate = float(np.mean(st == "held")) if n else float("nan")
        # reachable: the open pose does not start inside the object (a planner grasp whose
        # fingers were planned closed around a part the open fingers sweep through)
        reach = st != "penetrating"
        rrate = float(np.mean(st[reach] == "held")) if reach.any() else float("nan")
        others = Counter(x for x in st if x != "held")
        print(f"{g:10s} {n:11d} {rate:10.2f} {rrate:12.2f}  "
              + ", ".join(f"{k} {v}" for k, v in others.most_common()))


if __name__ == "__main__":
    main()
