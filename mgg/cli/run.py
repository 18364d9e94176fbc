"""``mgg run``: the whole pipeline (objects, generate, label, transfer, stats) in one command."""

from __future__ import annotations

from pathlib import Path

import click

from mgg.cli.options import threads_option
from mgg.cli.running import command_argv, execute, exit_if_failed


@click.command("run")
@click.argument("config", required=False, default=None)
@click.option("-c", "--config", "config_opt", default=None,
              help="Config name in configs/ (quick, default) or a TOML file; the same as CONFIG.")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder (default: the config's output.dir). Rerun into the same folder "
                   "to resume.")
@click.option("--jobs", "-j", type=int, default=None,
              help="Local worker processes (0 = every core; default: executor.jobs).")
@threads_option()
@click.option("--executor", "executor", type=click.Choice(["local", "ray"]), default=None,
              help="Where tasks run: a local process pool or a Ray cluster (default: executor.kind).")
@click.option("--address", default=None,
              help="Ray cluster address ('auto' on a cluster node, ray://HOST:10001 from outside); "
                   "empty starts a local Ray instance.")
@click.option("--seed", type=int, default=None, help="Run seed (default: run.seed).")
@click.option("--objects", "objects", multiple=True,
              help="An object set ('builtin' or a folder: GSO, YCB, plain meshes, layout detected) "
                   "in place of run.objects; repeat it for several sets in one run. Or comma-"
                   "separated ids of the config's set.")
@click.option("--object-ids-file", "ids_file", default=None,
              type=click.Path(exists=True, dir_okay=False),
              help="A file of object ids (one a line) to run: a subset (run.object_ids_file).")
@click.option("--progress/--no-progress", default=None,
              help="Show the progress bar (default: when stderr is a terminal).")
def run_cmd(config: str | None, config_opt: str | None, out: Path | None, jobs: int | None,
            threads: int | None, executor: str | None, address: str | None, seed: int | None, objects: tuple[str, ...], ids_file: str | None,
            progress: bool | None) -> None:
    """Run the whole pipeline for CONFIG (a TOML file or a name in configs/: quick, default).

    Writes every shard, manifest.json, config.toml, run.log and the stats into one folder.
    Killed or interrupted, the same command resumes where it stopped.

    Example: mgg run quick --out runs/quick
    """
    from mgg.config import load_config, override
    from mgg.errors import ConfigError
    from mgg.pipeline.plan import plan_run

    if config and config_opt and config != config_opt:
        raise ConfigError(f"two configs given ({config} and -c {config_opt}); give one")
    config = config or config_opt or "quick"
    cfg = load_config(config)
    cfg = override(cfg, executor__jobs=jobs, simulation__threads=threads, executor__kind=executor,
                   executor__address=address,
                   run__seed=seed, run__object_ids_file=ids_file)
    if objects:
        from mgg.cli.running import split_names

        sets = [o for o in objects if o == "builtin" or Path(o).expanduser().exists()]
        if sets and len(sets) < len(objects):
            raise ConfigError(f"--objects {' '.join(o for o in objects if o not in sets)!r}: not a "
                              f"folder; give object sets (folders) or ids of the config's set, not both")
        if sets:
            value = sets[0] if len(sets) == 1 else [{"path": o} for o in sets]
            cfg = override(cfg, run__objects=value, run__object_format="auto", run__object_ids=[])
        else:
            cfg = override(cfg, run__object_ids=[i for o in objects for i in split_names(o)])
    if address and cfg.executor.kind != "ray":
        raise ConfigError(f"--address {address} is a Ray cluster address; add --executor ray")
    out = out if out is not None else Path(cfg.output.dir)
    result = execute(cfg, plan_run(cfg), out, command_argv("run", [config]), progress=progress,
                     reports=True)
    exit_if_failed(result)
