"""``mgg import``, ``mgg export``, ``mgg export-scene``: data in from the released dataset and
out to other tools."""

from __future__ import annotations

from pathlib import Path

import click

from mgg.errors import MggError


@click.group("import")
def import_group() -> None:
    """Read grasps made by other tools into mgg shards.

    Example: mgg import mgg-json release/ --out runs/release
    """


@import_group.command("mgg-json")
@click.argument("src", type=click.Path(exists=True, path_type=Path))
@click.option("--out", "out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Run folder: OUT/generate/<gripper>/<object>.h5 and OUT/label/<gripper>/<object>.h5.")
@click.option("--objects", "objects", default=None,
              help="Object set holding the files' object_ID (default: the config's run.objects).")
@click.option("--format", "fmt", default=None, type=click.Choice(["auto", "folder", "gso", "ycb"]),
              help="Layout of the object set (default: the config's run.object_format).")
@click.option("--scale", type=float, default=None, help="Scale of the object set's meshes.")
@click.option("-c", "--config", "config", default=None, help="Config name or TOML file (default: default).")
@click.option("--quat-order", "quat_order", default="auto", type=click.Choice(["auto", "wxyz", "xyzw"]),
              help="Quaternion order of the files' poses (auto: the release's w-first, refused "
                   "when the grasps only face their object read x-y-z-w).")
@click.option("--table", "table", default=None, type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="TOML file of release tables ([<gripper>] id, palm_pos, palm_quat, joints, "
                   "joint_scale, joint_offset) replacing the grippers' own.")
@click.option("--force", is_flag=True, help="Replace shards already in OUT.")
def import_mgg_json(src: Path, out: Path, objects: str | None, fmt: str | None, scale: float | None,
                    config: str | None, quat_order: str, table: Path | None, force: bool) -> None:
    """Import the released MultiGripperGrasp JSON files under SRC (one per object-gripper pair).

    The release's labels become label shards (its fall times also kept in release_fall_time);
    `mgg label OUT --out NEW` re-labels the same grasps in MuJoCo and `mgg import compare NEW`
    sets the two side by side.

    Example: mgg import mgg-json release/ --out runs/release
    """
    from mgg.config import load_config, override
    from mgg.interop.mgg_json import import_release

    cfg = override(load_config(config), run__objects=objects, run__object_format=fmt, objects__scale=scale)
    result = import_release(src, out, cfg, quat_order=quat_order, table_file=table, force=force)
    for g, o, n in result.pairs:
        click.echo(f"{g}/{o}: {n} grasps")
    click.echo(f"imported {sum(n for _, _, n in result.pairs)} grasps of {len(result.pairs)} pairs "
               f"into {out}")


@import_group.command("compare")
@click.argument("run", type=click.Path(exists=True, path_type=Path))
def import_compare(run: Path) -> None:
    """Per gripper, the release's labels against mgg's in RUN's re-labelled label shards.

    Example: mgg import compare runs/relabelled
    """
    from mgg.interop.mgg_json import compare_release, format_release_comparison

    base = run / "label" if (run / "label").is_dir() else run
    shards = sorted(p for p in base.rglob("*.h5") if not p.name.startswith("."))
    rows = compare_release(shards)
    if not rows:
        raise MggError(f"{run}: no re-labelled imported shards (label shards with release_fall_time "
                       f"written by mgg label); import with `mgg import mgg-json DIR --out RUN`, then "
                       f"`mgg label RUN --out NEW` and compare NEW")
    click.echo("\n".join(format_release_comparison(rows)))


@click.command("export")
@click.argument("run", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--format", "fmt", required=True, type=click.Choice(["acronym", "npz"]),
              help="acronym: HDF5 per pair (grasps/transforms, grasps/qualities/mgg/..., object/...); "
                   "npz: plain numpy arrays per pair.")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder: OUT/<gripper>/<object>.h5 or .npz.")
@click.option("--stage", default="label", type=click.Choice(["label", "transfer"]),
              help="Which shards to export.")
def export_cmd(run: Path, fmt: str, out: Path, stage: str) -> None:
    """Export RUN's label (or transfer) shards to formats other grasp tools read.

    Example: mgg export runs/quick --format acronym --out exports/quick
    """
    from mgg.interop.export import export_run

    paths = export_run(run, fmt, out, stage)
    click.echo(f"wrote {len(paths)} {fmt} files into {out}")


@click.command("export-scene")
@click.argument("shard", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--index", "index", type=int, required=True, help="The grasp in this row of the shard.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="MJCF file to write (open it with `python -m mujoco.viewer --mjcf FILE`).")
def export_scene_cmd(shard: Path, index: int, out: Path) -> None:
    """One grasp of SHARD as an MJCF scene; from its keyframe "release", stepping is the test.

    Example: mgg export-scene runs/quick/label/franka/mug.h5 --index 0 --out mug_0.xml
    """
    from mgg.interop.export import export_scene

    path = export_scene(shard, index, out)
    click.echo(f"wrote {path}: keyframes start and release (load 'release' and step for the fall-off test)")
