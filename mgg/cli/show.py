"""``mgg show``: render one grasp of a shard (before closing and at the end of its test)."""

from __future__ import annotations

import os
from pathlib import Path

import click

from mgg.errors import MggError


@click.command("show")
@click.argument("shard", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--rank", "rank", type=int, default=None, help="The grasp of this rank (0 = best; label shards).")
@click.option("--index", "index", type=int, default=None, help="The grasp in this row of the shard.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="PNG file to write.")
@click.option("--size", type=int, default=480, help="Height and width of each picture [px].")
@click.option("--allow-mesh-change", is_flag=True, default=False,
              help="Show the grasp even if the object's mesh differs from the shard's.")
def show_cmd(shard: Path, rank: int | None, index: int | None, out: Path, size: int,
             allow_mesh_change: bool) -> None:
    """Render one grasp of SHARD (gripper and object) before closing and at the end of the test."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import numpy as np

    from mgg.cli.running import command_config
    from mgg.config import override
    from mgg.grippers.registry import get_gripper
    from mgg.io.shards import read_shard
    from mgg.pipeline.label import shard_object
    from mgg.report.png import write_png
    from mgg.report.render import render_grasp
    from mgg.sim.scene import build_scene

    if rank is not None and index is not None:
        raise MggError("give --rank or --index, not both")
    s = read_shard(shard)
    n = s.num_grasps
    if rank is not None:
        if "rank" not in s.grasps:
            raise MggError(f"{shard}: a {s.stage} shard has no ranks; use --index I")
        rows = np.flatnonzero(np.asarray(s.grasps["rank"]) == rank)
        if rows.size == 0:
            raise MggError(f"--rank {rank} is out of range; allowed: 0..{n - 1}")
        i = int(rows[0])
    else:
        i = 0 if index is None else index
        if not 0 <= i < n:
            raise MggError(f"--index {i} is out of range; allowed: 0..{n - 1}")
    cfg = override(command_config(None, shard), run__allow_mesh_change=allow_mesh_change)
    gripper = get_gripper(s.gripper)
    obj = shard_object(s.object, cfg, shard)
    scene = build_scene(gripper, obj, cfg.simulation)
    mode = "transfer" if s.stage == "transfer" else "label"
    img, res = render_grasp(scene, s.grasps["pose"][i], s.grasps["joints"][i], mode, (size, size))
    write_png(out, img)
    stored = ""
    if "fall_time" in s.grasps:
        stored = f" (stored: {float(s.grasps['fall_time'][i]):.3f} s, {s.grasps['status'][i]})"
    click.echo(f"{s.gripper}/{s.object_id} grasp {i}: {res.status}, fall time {res.fall_time:.3f} s"
               f"{stored} -> {out}")
