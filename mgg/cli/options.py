"""Options every command spells the same way: ``-c/--config``, ``--jobs``, ``--out``, ``--size``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import click

from mgg.errors import MggError

CONFIG_HELP = "Config: a name in configs/ (quick, default) or a TOML file."
JOBS_HELP = "Worker processes, one task each (0 = every core; default: executor.jobs)."
OUT_HELP = ("Run folder: shards go to OUT/<stage>/<gripper>/<object>.h5 (default: the config's "
            "output.dir). Rerun into the same folder to resume.")


def _parse_size(ctx: click.Context, param: click.Parameter, value: str | None) -> tuple[int, int] | None:
    """'960x480' -> (960, 480); '480' -> (480, 480)."""
    if value is None:
        return None
    try:
        parts = [int(x) for x in value.lower().split("x")]
    except ValueError:
        parts = []
    if len(parts) == 1:
        parts = parts * 2
    if len(parts) != 2 or min(parts) < 16 or max(parts) > 8192:
        raise MggError(f"--size {value!r} is not WIDTHxHEIGHT in pixels (16..8192); give e.g. "
                       "960x480, or 480 for a square")
    return parts[0], parts[1]


def size_option(default: str, what: str = "Image size") -> Callable[[Any], Any]:
    """``--size WxH`` (or ``--size N`` for N x N) [pixels]."""
    return click.option("--size", default=default, show_default=True, callback=_parse_size,
                        metavar="WxH", help=f"{what}, WIDTHxHEIGHT in pixels (N for NxN).")


def config_option(help_text: str = CONFIG_HELP) -> Callable[[Any], Any]:
    return click.option("-c", "--config", "config", default=None, help=help_text)


def jobs_option() -> Callable[[Any], Any]:
    return click.option("--jobs", "-j", type=int, default=None, help=JOBS_HELP)


THREADS_HELP = "Simulation threads within each worker process (0 = every core; default: simulation.threads, 1)."


def threads_option() -> Callable[[Any], Any]:
    return click.option("--threads", type=click.IntRange(0, 1024), default=None, help=THREADS_HELP)
