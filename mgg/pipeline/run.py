"""Running a plan into one output folder: ``mgg run`` (every stage) and the single-stage commands.

:func:`run_pipeline` runs objects -> generate -> label -> transfer -> stats for a configuration;
:func:`run_plan` runs any :class:`~mgg.pipeline.plan.RunPlan` (``mgg generate``, ``label`` and
``transfer`` plan one stage each) the same way, into one output folder::

    <out>/manifest.json        what ran, the config, package versions, durations, pairs per stage
    <out>/config.toml          the resolved configuration
    <out>/run.log              per-task detail (appended to by every attempt)
    <out>/generate|label|transfer/<gripper>/<object>.h5
    <out>/stats/               Table II and the transfer matrix (mgg run)

Every command holds the folder's lock (:mod:`mgg.pipeline.folder`), refuses a folder whose
shards were made with another configuration (:mod:`mgg.pipeline.compat`), maps its tasks with
an executor (:mod:`mgg.pipeline.executors`) through the one scheduler
(:mod:`mgg.pipeline.scheduler`) and keeps a manifest (:mod:`mgg.pipeline.manifest`).

Crash safety: shards are written atomically (:func:`mgg.io.shards.write_shard`) and every stage
derives its randomness from the run seed and the pair, so a run killed at any moment and started
again with the same command skips the complete shards, redoes the rest and ends with the same
shards as an uninterrupted run. The shards are the truth: the manifest is a report, never read to
decide what to skip.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mgg.config import Config, override
from mgg.errors import MggError, RunInterrupted
from mgg.pipeline.compat import CONFIG_FILE, check_same_config
from mgg.pipeline.executors import Executor, make_executor
from mgg.pipeline.folder import (
    LOG_FILE,
    RunLock,
    atomic_write_text,
    attach_log_file,
    ensure_writable,
    folder_error,
    is_folder_error,
    remove_stale_temporaries,
)
from mgg.pipeline.manifest import Manifest
from mgg.pipeline.plan import RunPlan, plan_run
from mgg.pipeline.scheduler import Scheduler, count_complete

log = logging.getLogger(__name__)


@dataclass
class RunResult:
    """What :func:`run_plan` did; ``manifest`` is the dict written to manifest.json."""

    out_dir: Path
    manifest: dict[str, Any]
    reports: dict[str, str]
    summary: str = ""  # Table II and the transfer matrix as text

    @property
    def failed(self) -> int:
        st = self.manifest["stages"]
        return sum(st[s]["failed"] + st[s]["blocked"] for s in st)


def write_reports(out: Path, cfg: Config) -> tuple[dict[str, str], str]:
    """Table II and the transfer matrix from the shards under ``out``, into ``out/stats``.

    Returns ({name: path written}, the tables as plain text).
    """
    from mgg.report import matrix, stats

    written: dict[str, str] = {}
    texts: list[str] = []
    dest = out / "stats"
    if stats.label_shards(out / "label"):
        table = stats.compute_stats(out / "label")
        for k, p in stats.write_stats(table, dest).items():
            written[f"table2_{k}"] = str(p)
        texts.append(stats.format_text(table))
    if (out / "transfer").is_dir() and matrix.transfer_shards(out / "transfer"):
        m = matrix.compute_matrix(out / "transfer", cfg.transfer.min_fall_time)
        for k, p in matrix.write_matrix(m, dest).items():
            written[f"transfer_matrix_{k}"] = str(p)
        texts.append(matrix.format_text(m))
    return written, "\n\n".join(texts)


def run_pipeline(cfg: Config, out_dir: str | os.PathLike | None = None, *,
                 executor: Executor | None = None, progress: bool = True,
                 command: Sequence[str] | None = None,
                 log_level: int = logging.INFO) -> RunResult:
    """Run objects -> generate -> label -> transfer -> stats for ``cfg`` into ``out_dir``.

    ``out_dir`` defaults to ``cfg.output.dir``. See :func:`run_plan` for the rest.
    """
    return run_plan(cfg, plan_run(cfg), out_dir, executor=executor, progress=progress,
                    command=command, log_level=log_level, reports=True)


def run_plan(cfg: Config, plan: RunPlan, out_dir: str | os.PathLike | None = None, *,
             executor: Executor | None = None, progress: bool = True,
             command: Sequence[str] | None = None, log_level: int = logging.INFO,
             reports: bool = False) -> RunResult:
    """Run ``plan``'s tasks for ``cfg`` into ``out_dir`` (default ``cfg.output.dir``).

    ``executor`` defaults to the one ``cfg.executor`` names (closed again at the end); a given
    executor is left open. Complete shards already in ``out_dir`` are kept, so calling this
    again after a crash or Ctrl-C finishes the run. ``command`` (the CLI's argv) is recorded in
    the manifest; ``reports``: write Table II and the transfer matrix at the end (``mgg run``).

    Raises :class:`~mgg.errors.RunInterrupted` on Ctrl-C/SIGTERM (after stopping the workers and
    writing the manifest), :class:`~mgg.errors.MggError` for an unwritable folder, a full disk,
    a folder of another configuration or a bad configuration. Failed pairs do not raise: they
    are counted in the manifest (see ``RunResult.failed``).
    """
    out = Path(out_dir if out_dir is not None else cfg.output.dir).expanduser()
    cfg = override(cfg, output__dir=str(out))
    check_same_config(out, cfg)  # refused before the lock file is touched; again under the lock
    ensure_writable(out)
    with RunLock(out):
        check_same_config(out, cfg)
        handler = attach_log_file(out, log_level)
        try:
            return _run_locked(cfg, out, plan, executor, progress, command, log_level, reports)
        except OSError as e:
            if is_folder_error(e):
                raise folder_error(out, e) from None
            raise
        finally:
            logging.getLogger("mgg").removeHandler(handler)
            handler.close()


def _run_locked(cfg: Config, out: Path, plan: RunPlan, executor: Executor | None, progress: bool,
                command: Sequence[str] | None, log_level: int, reports: bool) -> RunResult:
    from tqdm import tqdm

    remove_stale_temporaries(out)
    atomic_write_text(out / CONFIG_FILE, cfg.to_toml())
    own_executor = executor is None
    if executor is None:
        executor = make_executor(cfg.executor.kind, jobs=cfg.executor.jobs,
                                 address=cfg.executor.address, retries=cfg.executor.retries,
                                 log_file=out / LOG_FILE, log_level=log_level)
    manifest = Manifest(out, cfg, plan, executor, command)
    manifest.stages["stats"].total = int(reports)
    log.info("%s %s: %d pairs, %d objects, %d transfer targets, seed %d, executor %s with %d "
             "workers", "+".join(plan.stages), out, len(plan.pairs), len(plan.object_ids),
             len(plan.targets), cfg.run.seed, executor.name, executor.workers)
    manifest.write(force=True)
    # shards complete before this attempt start the bar, so the ETA reflects the work left
    total = sum(plan.totals().values()) + int(reports)
    bar = tqdm(total=total, initial=count_complete(plan, out),
               desc="mgg run" if reports else f"mgg {plan.stages[-1]}", unit="task",
               dynamic_ncols=True, disable=not progress, smoothing=0.05, file=sys.stderr)
    try:
        Scheduler(cfg, out, plan, executor, manifest, bar).run()
        written, summary = _reports(out, cfg, manifest) if reports else ({}, "")
        bar.update(int(reports))
        incomplete = sum(c.failed + c.blocked for c in manifest.stages.values())
        manifest.write(force=True, status="incomplete" if incomplete else "complete")
        log.info("%s %s in %.1f s", out, manifest.data["status"], time.monotonic() - manifest.t0)
        return RunResult(out, manifest.data, written, summary)
    except KeyboardInterrupt:
        executor.close(cancel=True)
        own_executor = False
        manifest.write(force=True, status="interrupted")
        log.warning("run %s interrupted", out)
        raise RunInterrupted(out) from None
    except BaseException as e:  # a full disk, a bad input, a bug: stop every worker first
        executor.close(cancel=True)
        own_executor = False
        try:
            manifest.data["error"] = str(e).splitlines()[0] if str(e) else type(e).__name__
            manifest.write(force=True, status="failed")
        except OSError:
            pass
        raise
    finally:
        bar.close()
        if own_executor:
            executor.close()


def _reports(out: Path, cfg: Config, manifest: Manifest) -> tuple[dict[str, str], str]:
    """The stats stage, in the driver: Table II and the transfer matrix, counted in the manifest."""
    st = manifest.stages["stats"]
    st.started = time.monotonic()
    t0 = time.perf_counter()
    written, summary = {}, ""
    try:
        written, summary = write_reports(out, cfg)
        st.done = 1
    except (MggError, ValueError) as e:
        st.failed = 1
        st.failures.append({"pair": "stats", "error": str(e).splitlines()[0]})
        log.error("stats failed: %s", e)
    st.task_seconds = time.perf_counter() - t0
    st.ended = time.monotonic()
    manifest.data["reports"] = written
    return written, summary
