"""``mgg generate``: plan candidate grasps for every (gripper, object) pair, one shard each."""

from __future__ import annotations

from pathlib import Path

import click

from mgg.cli.options import OUT_HELP, config_option, jobs_option
from mgg.cli.running import command_argv, execute, exit_if_failed, split_names
from mgg.errors import MggError


def resolve_objects(spec: str, set_spec: str = "builtin", fmt: str = "auto", scale: float = 1.0):
    """ObjectSources from an object set (a set name or folder) or from 'id1,id2' of ``set_spec``."""
    from mgg.objects.loaders import list_objects, select_objects

    if spec == "builtin" or Path(spec).is_dir():
        return list_objects(spec, fmt, scale)
    return select_objects(list_objects(set_spec, fmt, scale), split_names(spec), set_spec)


@click.command("generate")
@click.option("--grippers", "grippers", required=True,
              help="Comma-separated gripper names (or 'all').")
@click.option("--objects", "objects", required=True,
              help="An object set ('builtin' or a folder) or comma-separated object ids.")
@click.option("--num", type=int, default=None, help="Candidates per pair (planner.num_candidates).")
@click.option("--seed", type=int, default=None, help="Run seed (run.seed).")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help=OUT_HELP)
@jobs_option()
@config_option()
@click.option("--progress/--no-progress", default=None,
              help="Show the progress bar (default: when stderr is a terminal).")
def generate_cmd(grippers: str, objects: str, num: int | None, seed: int | None,
                 out: Path | None, jobs: int | None, config: str | None,
                 progress: bool | None) -> None:
    """Plan candidate grasps of GRIPPERS on OBJECTS with the annealing contact-energy planner.

    Resumable: pairs whose shard is complete are skipped.

    Example: mgg generate --grippers franka,shadow --objects cube_5cm,mug --num 200 --out runs/mine
    """
    from mgg.config import load_config, override
    from mgg.pipeline.plan import plan_generate

    cfg = override(load_config(config), planner__num_candidates=num, run__seed=seed,
                   executor__jobs=jobs, output__dir=str(out) if out is not None else None)
    names = split_names(grippers)
    if not names:
        raise MggError("--grippers is empty; give names like franka,shadow or 'all'")
    sources = resolve_objects(objects, cfg.run.objects, cfg.run.object_format, cfg.objects.scale)
    if not sources:
        raise MggError(f"--objects {objects!r}: no objects found")
    plan = plan_generate(names, sources)
    result = execute(cfg, plan, Path(cfg.output.dir), command_argv("generate"), progress=progress)
    exit_if_failed(result)
