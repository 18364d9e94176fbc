"""What every shard-writing command shares: run a plan through the one scheduler, stop cleanly
on Ctrl-C or SIGTERM with the command that resumes, and print the same summary.

``mgg run``, ``generate``, ``label`` and ``transfer`` all call :func:`execute`: one progress bar
over every task, ``--jobs`` worker processes (or Ray), one config-compatibility policy
(:mod:`mgg.pipeline.compat`).
"""

from __future__ import annotations

import contextlib
import logging
import shlex
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import click

from mgg.errors import ShardError, StopRequested

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from mgg.config import Config
    from mgg.pipeline.plan import RunPlan
    from mgg.pipeline.run import RunResult


def split_names(text: str | None) -> tuple[str, ...]:
    """'a,b c' -> ('a', 'b', 'c')."""
    if not text:
        return ()
    return tuple(x.strip() for x in text.replace(" ", ",").split(",") if x.strip())


def command_config(config: str | None, shard: Path | None) -> Config:
    """--config if given, else the configuration stored in ``shard`` (with every core for
    ``executor.jobs``: a shard stores a task's single-threaded one), else the defaults."""
    from mgg.config import load_config, override
    from mgg.io.shards import shard_config

    if config:
        return load_config(config)
    if shard is not None:
        try:
            return override(shard_config(shard), executor__jobs=0)
        except ShardError as e:  # a shard of an older mgg, or written by hand
            log.warning("%s; using the defaults", e)
    return load_config(None)


def command_argv(name: str, fallback: list[str] | None = None) -> list[str]:
    """This command's arguments as typed (``sys.argv`` after ``mgg``), or ``fallback``."""
    if len(sys.argv) > 1 and sys.argv[1] == name:
        return [name, *sys.argv[2:]]
    return [name, *(fallback or [])]


def resume_command(argv: list[str], out: Path) -> str:
    """The command to type to resume: the same one, with --out made explicit."""
    args = list(argv)
    if "--out" not in args and not any(a.startswith("--out=") for a in args):
        args += ["--out", str(out)]
    return "mgg " + " ".join(shlex.quote(a) for a in args)


@contextlib.contextmanager
def _console_level(level: int) -> Iterator[None]:
    """Per-task detail goes to OUT/run.log; the terminal shows the bar, warnings and errors
    (and the detail too with -v)."""
    console = [h for h in logging.getLogger().handlers
               if isinstance(h, logging.StreamHandler) and not isinstance(h, logging.FileHandler)]
    old = [h.level for h in console]
    for h in console:
        h.setLevel(max(h.level, level))
    try:
        yield
    finally:
        for h, lv in zip(console, old, strict=True):
            h.setLevel(lv)


def _stop(signum, frame):  # Ctrl-C, or SIGTERM as SLURM and cloud schedulers send first
    raise StopRequested


@contextlib.contextmanager
def _stop_on_signals() -> Iterator[None]:
    old = {}
    try:
        # SIGINT too: a shell starts background jobs with SIGINT ignored, and `kill -INT` should
        # still stop the run cleanly
        for sig in (signal.SIGTERM, signal.SIGINT):
            old[sig] = signal.signal(sig, _stop)
    except ValueError:  # not the main thread (e.g. inside a test runner's thread)
        pass
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def execute(cfg: Config, plan: RunPlan, out: Path, argv: list[str], *,
            progress: bool | None = None, reports: bool = False) -> RunResult:
    """Run ``plan`` into ``out`` and print the summary; exits 130 when interrupted and 1 when a
    task failed (after the summary)."""
    from tqdm.contrib.logging import logging_redirect_tqdm

    from mgg.errors import RunInterrupted
    from mgg.pipeline.run import run_plan

    if progress is None:
        progress = sys.stderr.isatty()
    verbose = click.get_current_context().find_root().params.get("verbose", 0)
    # run.log on a full disk: the run stops with one line, not a logging traceback per record
    logging.raiseExceptions = False
    try:
        with _stop_on_signals(), logging_redirect_tqdm(), \
                _console_level(logging.INFO if verbose else logging.WARNING):
            result = run_plan(cfg, plan, out, progress=progress, command=["mgg", *argv],
                              reports=reports)
    except (RunInterrupted, KeyboardInterrupt):
        # the run is stopped and its manifest written: a signal during the exit (a second
        # Ctrl-C, one still pending) must not turn it into a kill by SIGINT
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        click.echo(f"mgg: interrupted; complete shards are kept. Resume with: "
                   f"{resume_command(argv, out)}", err=True)
        sys.exit(130)
    print_summary(result)
    return result


def print_summary(result: RunResult) -> None:
    """Status, time, and per stage the tasks done, already complete and failed."""
    m, out = result.manifest, result.out_dir
    n = len(m["attempts"])
    took = f"{m['attempts'][-1].get('seconds', 0):.0f} s"
    if n > 1:
        took += f"; {m['seconds']:.0f} s over {n} attempts"
    click.echo(f"{m['status']}: {out}  ({took})")
    for stage, c in m["stages"].items():
        if not c["total"]:
            continue
        bad = c["failed"] + c["blocked"]
        line = f"  {stage:9s} {c['done']:5d}/{c['total']:<5d}"
        if c["skipped"]:
            line += f"  ({c['skipped']} already complete)"
        if bad:
            line += f"  {bad} FAILED: " + "; ".join(f"{f['pair']}: {f['error']}"
                                                  for f in c["failures"][:3])
        click.echo(line)
    if result.summary:
        click.echo("\n" + result.summary + "\n")
    if result.reports:
        click.echo(f"tables and figures: {out / 'stats'}")


def exit_if_failed(result: RunResult) -> None:
    """Exit 1, naming run.log, when a task failed or was blocked."""
    if result.failed:
        click.echo(f"mgg: {result.failed} task(s) failed; details in "
                   f"{result.out_dir / 'run.log'}; run the same command again to retry them",
                   err=True)
        sys.exit(1)
