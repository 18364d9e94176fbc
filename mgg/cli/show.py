"""``mgg show``: picture one grasp of a shard: where its test starts and a little after its
verdict (re-simulated)."""

from __future__ import annotations

import os
from pathlib import Path

import click

from mgg.cli.options import config_option, size_option


@click.command("show")
@click.argument("shard", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--rank", "rank", type=int, default=None, help="The grasp of this rank (0 = best; label shards).")
@click.option("--index", "index", type=int, default=None, help="The grasp in this row of the shard.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="PNG file to write.")
@size_option("480x480", "Size of each of the two pictures")
@click.option("--after", "after", type=float, default=None,
              help="[s] how long past the verdict the end picture is (default 0.2).")
@config_option("Config whose simulation settings to use (default: the one stored in SHARD).")
@click.option("--allow-mesh-change", is_flag=True, default=False,
              help="Show the grasp even if the object's mesh differs from the shard's.")
def show_cmd(shard: Path, rank: int | None, index: int | None, out: Path, size: tuple[int, int],
             after: float | None, config: str | None, allow_mesh_change: bool) -> None:
    """Picture one grasp of SHARD: at the start of its test (left; the planner's closed joints,
    or the open pose for a transfer shard) and some tenths of a second past the test's verdict
    (right), with the contacts and gravity marked.

    Example: mgg show runs/quick/label/franka/mug.h5 --rank 0 --out mug.png
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    from mgg.api import AFTER_VERDICT, replay, shard_scene
    from mgg.errors import MggError
    from mgg.report.png import write_png
    from mgg.report.render import render_replay

    if rank is not None and index is not None:
        raise MggError("give --rank or --index, not both")
    wait = AFTER_VERDICT if after is None else after
    if not 0.0 <= wait <= 5.0:
        raise MggError(f"--after {wait} is out of range; allowed: 0 to 5 s")
    _, scene = shard_scene(shard, config, allow_mesh_change=allow_mesh_change)
    r = replay(shard, index, rank=rank, after_time=wait, scene=scene)
    write_png(out, render_replay(r, size))
    res, st = r.result, r.stored
    stored = ""
    if "fall_time" in st:
        stored = f" (stored: {float(st['fall_time']):.3f} s, {st['status']})"
    click.echo(f"{r.scene.gripper.name}/{r.scene.object_id} grasp {r.index}: {res.status}, "
               f"fall time {res.fall_time:.3f} s{stored} -> {out}")
