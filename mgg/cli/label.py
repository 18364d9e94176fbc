"""``mgg label``: the fall-off test of every candidate of a run's generate shards."""

from __future__ import annotations

import logging
from pathlib import Path

import click

from mgg.cli.options import CONFIG_HELP, OUT_HELP, config_option, jobs_option, threads_option
from mgg.cli.running import command_argv, command_config, execute, exit_if_failed
from mgg.errors import MggError

log = logging.getLogger(__name__)


@click.command("label")
@click.argument("generate_dir", type=click.Path(exists=True, path_type=Path))
@click.option("--out", "out", default=None, type=click.Path(file_okay=False, path_type=Path),
              help=OUT_HELP)
@jobs_option()
@threads_option()
@config_option(CONFIG_HELP + " Default: the one stored in the generate shards.")
@click.option("--progress/--no-progress", default=None,
              help="Show the progress bar (default: when stderr is a terminal).")
@click.option("--allow-mesh-change", is_flag=True, default=None,
              help="Label even where an object's mesh differs from the one generated on "
                   "(run.allow_mesh_change).")
def label_cmd(generate_dir: Path, out: Path | None, jobs: int | None, threads: int | None,
              config: str | None, progress: bool | None, allow_mesh_change: bool | None) -> None:
    """Label every candidate grasp under GENERATE_DIR by its fall-off time.

    GENERATE_DIR is a run folder holding generate/ (or that folder, or one shard). Resumable:
    complete label shards are kept.

    Example: mgg label runs/mine --out runs/mine --jobs 2
    """
    from mgg.config import override
    from mgg.io.shards import open_checked, read_shard
    from mgg.pipeline.label import check_recorded_mesh, find_generate_shards
    from mgg.pipeline.plan import plan_label

    shards = find_generate_shards(generate_dir)
    if not shards:
        raise MggError(f"{generate_dir}: no generate shards; run `mgg generate` first")
    pairs = {}
    for p in shards:  # every shard checked (checksum, names) before its config is trusted
        f = open_checked(p)
        try:
            stage, g, o = str(f.attrs["stage"]), str(f.attrs["gripper"]), str(f.attrs["object_id"])
        finally:
            f.close()
        if stage == "generate":
            pairs[(g, o)] = p
    if not pairs:
        raise MggError(f"{generate_dir}: no generate shards (only {stage} ones); run `mgg generate` first")
    cfg = override(command_config(config, shards[0]), executor__jobs=jobs,
                   simulation__threads=threads,
                   output__dir=str(out) if out is not None else None,
                   run__allow_mesh_change=allow_mesh_change or None)
    for p in pairs.values():
        check_recorded_mesh(read_shard(p, fields=[]).object, cfg, p)
    out = Path(cfg.output.dir)
    result = execute(cfg, plan_label(pairs), out, command_argv("label"), progress=progress)
    exit_if_failed(result)
