"""Throughput of the labeller and its overhead over an honest replay of the same physics.

On planner candidates (generate shards, e.g. ``mgg generate --grippers franka,shadow --objects
cube_5cm,mug --num 220 --seed 1 --out /tmp/cands``), for each pair:

- **harness**: the labeller (``mgg.sim.labeller``), disturbance test off and on; grasps per
  CPU-second (``time.process_time`` of this process, every thread);
- **replay**: the labeller's own event schedule for every grasp (the same start states, the
  same steps, the weld released and the object floated at the same steps, the same forces,
  the disturbance directions restored from the same held state) played with MuJoCo's C
  stepping and no Python per step: ``mj_step(m, d, n)`` between events, ``rollout`` for the
  force ramps. The ratio harness / replay is what the labeller's bookkeeping costs;
- **main** (``--compare-with DIR``, a checkout of an earlier mgg): that code's labeller on the
  same candidates, run in a subprocess, for the before/after ratio.

It ends with each pair's figures against the targets: harness / replay at most 1.10, and (with
``--compare-with``) at least 3x the earlier labeller's grasps per CPU-second, disturbance off.

    python scripts/bench_label.py /tmp/cands/generate --pairs franka/cube_5cm,franka/mug \\
        --compare-with /tmp/main0
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

#: the labeller's bookkeeping over MuJoCo's own stepping of the same schedule, and the speed-up
#: over an earlier labeller (``--compare-with``) with the disturbance test off
HARNESS_TARGET, SPEEDUP_TARGET = 1.10, 3.0


def candidates(root: Path, pair: str, n: int):
    """The pair's palm poses and joints, read with plain h5py so that an earlier mgg (which
    may not read this shard schema) labels the same candidates; the shard is verified first by
    the current mgg (the parent process)."""
    import h5py

    g, o = pair.split("/")
    with h5py.File(root / g / f"{o}.h5", "r") as f:
        poses, joints = f["grasps/pose"][()], f["grasps/joints"][()]
    n = n or len(poses)
    return g, o, poses[:n], joints[:n]


def scene_of(g: str, o: str):
    from mgg.config import Config
    from mgg.grippers.registry import get_gripper
    from mgg.objects.loaders import find_object
    from mgg.objects.prepare import prepare_object
    from mgg.sim.scene import build_scene

    cfg = Config()
    return build_scene(get_gripper(g), prepare_object(find_object(o), cfg.objects), cfg.simulation), cfg


def old_throughput(root: Path, pair: str, n: int, repeat: int) -> dict:
    """Grasps per CPU-second of whichever mgg is importable (an earlier checkout's too)."""
    from mgg.sim.falloff import run_grasps

    g, o, poses, joints = candidates(root, pair, n)
    scene, _ = scene_of(g, o)
    run_grasps(scene, poses[:2], joints[:2])
    best = None
    for _ in range(repeat):
        c0 = time.process_time()
        r = run_grasps(scene, poses, joints, jobs=1)
        c = time.process_time() - c0
        best = c if best is None else min(best, c)
    held = float(np.mean(np.asarray(r.status).astype(str) == "held"))
    return {"cpu": best, "n": len(poses), "steps": int(np.sum(r.steps)), "held": held}


def replay(scene, poses, joints, lab, dist) -> tuple[float, int]:
    """CPU seconds and steps of the labeller's schedule played without Python per step."""
    import mujoco
    from mujoco import _rollout

    from mgg.sim.controller import closing_ctrl, initial_joints, set_start_state

    m = scene.model
    d = mujoco.MjData(m)
    ro = _rollout.Rollout(nthread=0)
    st = mujoco.mjtState
    full, whole = int(st.mjSTATE_FULLPHYSICS), int(st.mjSTATE_INTEGRATION)
    # rollout starts from a reset MjData: the targets, the weld switch and its anchor go in
    # with the force (mjtState bit order: ctrl, xfrc_applied, eq_active, mocap pos, quat)
    cspec = int(st.mjSTATE_CTRL | st.mjSTATE_XFRC_APPLIED | st.mjSTATE_EQ_ACTIVE
                | st.mjSTATE_MOCAP_POS | st.mjSTATE_MOCAP_QUAT)
    x0, e0 = m.nu, m.nu + 6 * m.nbody
    nc = e0 + m.neq + 7 * m.nmocap
    lift = -float(m.body_mass[scene.object_body]) * np.asarray(m.opt.gravity)
    snap = np.empty(mujoco.mj_stateSize(m, whole))
    s0 = np.empty((1, mujoco.mj_stateSize(m, full)))
    dt = m.opt.timestep
    steps = 0
    c0 = time.process_time()
    for g, ev in sorted(lab.schedule.items()):
        q = initial_joints(scene, joints[g], "label")
        set_start_state(scene, d, q, scene.object_start_pose(poses[g]))
        d.ctrl[:] = closing_ctrl(scene, q, squeeze=True)  # the labeller's targets for given joints
        t = 0
        if ev["float"] >= 0:
            mujoco.mj_step(m, d, ev["float"])
            t = ev["float"]
            d.eq_active[scene.hold_eq] = 0
            if scene.float_eq >= 0:
                d.eq_active[scene.float_eq] = 1
            d.xfrc_applied[scene.object_body, :3] = lift
        if ev["release"] >= 0:
            mujoco.mj_step(m, d, ev["release"] - t)
            t = ev["release"]
            d.eq_active[scene.hold_eq] = 0
            if scene.float_eq >= 0:
                d.eq_active[scene.float_eq] = 0
            d.xfrc_applied[scene.object_body, :3] = 0.0
        mujoco.mj_step(m, d, ev["falloff_steps"] - t)
        steps += ev["falloff_steps"]
        if ev.get("disturb"):
            mujoco.mj_getState(m, d, snap, whole)
            for k, n in enumerate(ev["disturb"]):
                mujoco.mj_setState(m, d, snap, whole)
                ctl = np.zeros((1, n, nc))
                ramp = np.minimum(np.arange(1, n + 1) * dt * dist.rate, dist.cap)
                ctl[0, :, :m.nu] = d.ctrl
                f0 = x0 + 6 * scene.object_body
                ctl[0, :, f0:f0 + 3] = ramp[:, None] * lab.push[k]
                ctl[0, :, e0:e0 + m.neq] = d.eq_active
                ctl[0, :, e0 + m.neq:] = np.concatenate([d.mocap_pos.ravel(), d.mocap_quat.ravel()])
                mujoco.mj_getState(m, d, s0[0], full)
                ro.rollout([m], [d], n, cspec, s0, d.qacc_warmstart.copy()[None], ctl,
                           np.empty((1, n, s0.shape[1])), np.empty((1, n, m.nsensordata)), None)
                steps += n
    return time.process_time() - c0, steps


def harness(root: Path, pair: str, n: int, repeat: int, backend: str = "mujoco") -> list[dict]:
    from mgg.sim.labeller import Labeller

    g, o, poses, joints = candidates(root, pair, n)
    scene, cfg = scene_of(g, o)
    rows = []
    for dist in (None, cfg.disturbance):
        Labeller(scene, "label", dist, backend, jobs=1).run(poses[:2], joints[:2])  # warm up
        best = None
        for _ in range(repeat):
            lab = Labeller(scene, "label", dist, backend, jobs=1)
            c0 = time.process_time()
            r = lab.run(poses, joints)
            c_h = time.process_time() - c0
            c_r, steps_r = replay(scene, poses, joints, lab, cfg.disturbance)
            cand = (c_h, c_r, steps_r, r)
            best = cand if best is None or cand[0] < best[0] else best
        c_h, c_r, steps_r, r = best
        held = r.status == "held"
        rows.append({"pair": pair, "disturbance": dist is not None, "n": len(poses), "cpu": c_h,
                     "replay": c_r, "steps": int(r.steps.sum()), "replay_steps": steps_r,
                     "held": float(held.mean()), "held_n": int(held.sum())})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("generate_dir", type=Path)
    ap.add_argument("--pairs", default="franka/cube_5cm,franka/mug,shadow/cube_5cm,shadow/mug")
    ap.add_argument("--n", type=int, default=0, help="candidates per pair (0: all)")
    ap.add_argument("--repeat", type=int, default=2, help="best of this many runs")
    ap.add_argument("--compare-with", type=Path, default=None,
                    help="a checkout of an earlier mgg whose labeller is timed on the same candidates")
    ap.add_argument("--backend", default="mujoco", choices=["mujoco", "warp"],
                    help="the harness's backend (the replay is MuJoCo's C stepping either way; "
                         "scripts/bench_warp.py compares the two backends in detail)")
    ap.add_argument("--old-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    pairs = args.pairs.split(",")
    if not args.old_only:
        from mgg.io.shards import read_shard

        for p in pairs:  # a corrupt or foreign shard is refused here, before anything is timed
            g, o = p.split("/")
            read_shard(args.generate_dir / g / f"{o}.h5")
    if args.old_only:
        print(json.dumps({p: old_throughput(args.generate_dir, p, args.n, args.repeat) for p in pairs}))
        return
    old = {}
    if args.compare_with is not None:
        env = dict(os.environ, PYTHONPATH=str(args.compare_with), MGG_HOME=str(args.compare_with))
        out = subprocess.run([sys.executable, __file__, str(args.generate_dir), "--pairs", args.pairs,
                              "--n", str(args.n), "--repeat", str(args.repeat), "--old-only"],
                             env=env, capture_output=True, text=True, check=True, cwd=args.compare_with)
        old = json.loads(out.stdout.strip().splitlines()[-1])
    print("CPU seconds (process time, one thread); grasps/CPU-s; harness / replay of the same schedule")
    print(f"{'pair':18s} {'disturb':7s} {'n':>4s} {'held':>5s} {'grasps/cpu-s':>12s} {'us/step':>8s} "
          f"{'harness/replay':>14s} {'main g/cpu-s':>12s} {'new/main':>8s} {'extra cpu-s per held':>20s}")
    verdicts = []
    for p in pairs:
        rows = harness(args.generate_dir, p, args.n, args.repeat, args.backend)
        base = rows[0]
        for r in rows:
            o = old.get(p)
            old_rate = o["n"] / o["cpu"] if o else float("nan")
            rate = r["n"] / r["cpu"]
            ratio = r["cpu"] / r["replay"]
            on = "on" if r["disturbance"] else "off"
            verdicts.append(f"{p} disturbance {on}: harness / replay {ratio:.3f} "
                            f"{'<=' if ratio <= HARNESS_TARGET else '>'} {HARNESS_TARGET:.2f}")
            if o and not r["disturbance"]:
                x = rate / old_rate
                verdicts.append(f"{p}: {x:.2f}x the compared labeller's grasps per CPU-second "
                                f"{'>=' if x >= SPEEDUP_TARGET else '<'} {SPEEDUP_TARGET:.1f}")
            extra = ((r["cpu"] - base["cpu"]) / max(1, r["held_n"])) if r["disturbance"] else float("nan")
            print(f"{p:18s} {str(r['disturbance']):7s} {r['n']:4d} {r['held']:5.0%} {rate:12.1f} "
                  f"{r['cpu'] / r['steps'] * 1e6:8.1f} {r['cpu'] / r['replay']:14.3f} "
                  f"{old_rate:12.1f} {rate / old_rate:8.2f} {extra:20.4f}", flush=True)
            if o and not r["disturbance"]:
                print(f"{'':18s} main: {o['n']} grasps, {o['steps']} steps, held {o['held']:.0%}, "
                      f"{o['cpu']:.2f} cpu-s; new: {r['steps']} steps, {r['cpu']:.2f} cpu-s")
    print("targets:")
    for v in verdicts:
        print("  " + v)


if __name__ == "__main__":
    main()
