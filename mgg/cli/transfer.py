"""``mgg transfer`` and ``mgg transfer-matrix``: move successful grasps between grippers."""

from __future__ import annotations

import logging
from pathlib import Path

import click

from mgg.cli.options import CONFIG_HELP, OUT_HELP, config_option, jobs_option, threads_option
from mgg.cli.running import command_argv, command_config, execute, exit_if_failed, split_names
from mgg.errors import MggError, UnknownObject

log = logging.getLogger(__name__)


def _run_config(config: str | None, label_dir: Path):
    """The run's configuration: --config if given, else the run folder's ``config.toml``, else
    the one stored in the label shards, else the defaults."""
    from mgg.config import load_config
    from mgg.transfer.sampling import find_label_shards, label_root

    if config:
        return load_config(config)
    root = label_root(label_dir)
    for cand in (root.parent / "config.toml", root / "config.toml"):
        if cand.is_file():
            return load_config(cand)
    shards = find_label_shards(label_dir)
    return command_config(None, next(iter(shards.values())) if shards else None)


def _print_matrix(out: Path, min_fall_time: float, write: bool = True,
                  max_penetration: float | None = None, exclude: tuple[str, ...] = ()) -> None:
    from mgg.report.matrix import compute_matrix, format_text, transfer_shards, write_matrix

    if not transfer_shards(out):
        raise MggError(f"{out}: no transfer shards; run `mgg transfer LABEL_DIR --out {out}` first")
    m = compute_matrix(out, min_fall_time=min_fall_time, max_penetration=max_penetration,
                       exclude=exclude)
    click.echo(format_text(m))
    if write:
        paths = write_matrix(m, out / "stats")
        click.echo("written: " + ", ".join(str(p) for p in paths.values()))


@click.command("transfer")
@click.argument("label_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", "out", default=None, type=click.Path(file_okay=False, path_type=Path),
              help=OUT_HELP)
@click.option("--targets", default=None,
              help="Comma-separated target grippers, or 'all' (default: every gripper in LABEL_DIR).")
@click.option("--objects", "object_ids", default=None, help="Comma-separated object ids (default: all).")
@click.option("--per-pair", type=int, default=None,
              help="Successful source grasps sampled per object-gripper pair (default 500).")
@click.option("--min-fall-time", type=float, default=None,
              help="[s] fall time a grasp needs to count as successful (default 3).")
@jobs_option()
@threads_option()
@config_option(CONFIG_HELP + " Default: the label run's config.toml, else the one stored in "
               "its shards.")
@click.option("--matrix/--no-matrix", default=True, help="Print and write the transfer matrix at the end.")
@click.option("--progress/--no-progress", default=None,
              help="Show the progress bar (default: when stderr is a terminal).")
@click.option("--allow-mesh-change", is_flag=True, default=None,
              help="Transfer even where an object's mesh differs from the one labelled "
                   "(run.allow_mesh_change).")
def transfer_cmd(label_dir: Path, out: Path | None, targets: str | None, object_ids: str | None,
                 per_pair: int | None, min_fall_time: float | None, jobs: int | None,
                 threads: int | None, config: str | None, matrix: bool, progress: bool | None,
                 allow_mesh_change: bool | None) -> None:
    """Transfer the successful grasps in LABEL_DIR to other grippers and label them.

    LABEL_DIR is a run folder holding label/ (or the label/ folder itself). Resumable: complete
    shards are kept; run again to finish an interrupted run.

    Example: mgg transfer runs/mine --out runs/mine --targets all --per-pair 100
    """
    from mgg.config import override
    from mgg.pipeline.plan import plan_transfer
    from mgg.transfer.sampling import find_label_shards

    shards = find_label_shards(label_dir)
    if not shards:
        raise MggError(f"{label_dir}: no label shards (<gripper>/<object>.h5); run `mgg label` first")
    cfg = override(_run_config(config, label_dir), transfer__per_pair=per_pair,
                   transfer__min_fall_time=min_fall_time, executor__jobs=jobs,
                   simulation__threads=threads,
                   output__dir=str(out) if out is not None else None,
                   run__allow_mesh_change=allow_mesh_change or None)
    out = Path(cfg.output.dir)
    sources = sorted({g for g, _ in shards})
    objects = sorted({o for _, o in shards})
    for o in split_names(object_ids):
        if o not in objects:
            raise UnknownObject(o, objects, where=f"the label shards of {label_dir}")
    # which pairs to run is this call's choice, not part of the configuration its shards record
    names = split_names(targets) or cfg.transfer.targets or tuple(sources)
    plan = plan_transfer(names, split_names(object_ids) or objects, label_dir)
    _refuse_nothing_to_transfer(shards, plan.object_ids, cfg, label_dir)
    click.echo(f"transfer: {len(sources)} source grippers x {len(plan.object_ids)} objects -> "
               f"{len(plan.targets)} targets, up to {cfg.transfer.per_pair} grasps per pair, "
               f"into {out}", err=True)
    result = execute(cfg, plan, out, command_argv("transfer"), progress=progress)
    st = result.manifest["stages"]["transfer"]
    if matrix and st["done"]:
        _print_matrix(out, cfg.transfer.min_fall_time)
    exit_if_failed(result)


def _refuse_nothing_to_transfer(shards: dict, object_ids, cfg, label_dir: Path) -> None:
    """MggError, before anything is written, when no selected label grasp is a success."""
    from mgg.io.shards import read_shard
    from mgg.transfer.sampling import successful_mask

    wanted = set(object_ids)
    for (_, o), p in shards.items():
        d = read_shard(p, fields=["fall_time", "status"]) if o in wanted else None
        if d is not None and successful_mask(d.grasps["fall_time"], d.grasps["status"],
                                             cfg.transfer.min_fall_time).any():
            return
    raise MggError(f"{label_dir}: no labelled grasp of {', '.join(sorted(wanted))} held for "
                   f"transfer.min_fall_time = {cfg.transfer.min_fall_time:g} s, so there is nothing "
                   "to transfer; label more candidates (mgg generate --num) or lower --min-fall-time")


@click.command("transfer-matrix")
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--min-fall-time", type=float, default=3.0, show_default=True,
              help="[s] fall time a transferred grasp needs to count as successful.")
@click.option("--write/--no-write", default=True,
              help="Also write RUN_DIR/stats/transfer_matrix.{csv,md,png}.")
@click.option("--max-penetration", type=float, default=None,
              help="[m] count grasps that start deeper in the object as failures (those past "
                   "simulation.max_penetration are 'penetrating' failures already).")
@click.option("--exclude", default="", metavar="STATUSES",
              help="Leave grasps of these statuses out of the matrix, e.g. penetrating,no_contact "
                   "(started inside the object, out of the target's reach).")
def transfer_matrix_cmd(run_dir: Path, min_fall_time: float, write: bool,
                        max_penetration: float | None, exclude: str) -> None:
    """Print the source x target transfer matrix (the paper's Table III) of RUN_DIR.

    Example: mgg transfer-matrix runs/quick --exclude penetrating,no_contact
    """
    from mgg.io.schema import STATUSES

    statuses = tuple(x for x in exclude.split(",") if x)
    bad = [x for x in statuses if x not in STATUSES]
    if bad:
        raise MggError(f"--exclude {','.join(bad)}: not a status; allowed: {', '.join(STATUSES)}")
    _print_matrix(run_dir, min_fall_time, write, max_penetration, statuses)
