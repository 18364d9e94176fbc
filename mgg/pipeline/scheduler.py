"""The one scheduler: every command's tasks, submitted as soon as their inputs exist.

An object's generate tasks start once it is prepared, a pair's label task once its generate
shard is written, an object's transfer tasks once every gripper's label shard of it is written
(or at once, when the plan does not label). A task whose output is already complete is counted
and not run; one whose output is damaged (its checksum fails, rows are missing) has it moved
aside to ``<name>.corrupt`` with one warning naming it, and runs; a failed task blocks what depends on it. Progress is one bar over every task of
every stage, with the time left; the counts go to the manifest.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path
from typing import Any

from mgg.config import Config
from mgg.io.shards import is_complete, shard_path
from mgg.pipeline import tasks
from mgg.pipeline.executors import (
    Executor,
    Task,
    TaskResult,
    is_disk_full,
    output_complete,
    remove_incomplete,
)
from mgg.pipeline.folder import folder_error
from mgg.pipeline.manifest import Manifest
from mgg.pipeline.plan import STAGES, RunPlan

log = logging.getLogger(__name__)

#: queue order: objects first (everything waits for them), then the stage nearest to done, so
#: pairs are finished early and a stopped run leaves whole pairs behind
PRIORITY = {"objects": 0, "transfer": 1, "label": 2, "generate": 3}


def count_complete(plan: RunPlan, out: Path) -> int:
    """Shards of the plan's tasks that are complete in ``out`` already."""
    n = 0
    for stage in ("generate", "label"):
        if stage in plan.stages:
            n += sum(is_complete(shard_path(out, stage, g, o)) for g, o in plan.pairs)
    if "transfer" in plan.stages:
        n += sum(is_complete(shard_path(out, "transfer", t, o))
                 for t in plan.targets for o in plan.object_ids)
    return n


class Scheduler:
    """Submits each task of ``plan`` once its inputs exist and counts what became of it."""

    def __init__(self, cfg: Config, out: Path, plan: RunPlan, executor: Executor,
                 manifest: Manifest, bar: Any) -> None:
        self.out, self.plan, self.ex, self.m, self.bar = out, plan, executor, manifest, bar
        self.cfg = tasks.task_config(cfg, out, executor.name)
        self.sources = {o.id: o for o in plan.sources}
        self.label_dir = plan.label_dir or str(out / "label")
        self.labels_left = {o: {g for g, oo in plan.pairs if oo == o} for o in plan.object_ids}
        self.labels_failed: dict[str, list[str]] = {o: [] for o in plan.object_ids}

    def _runs(self, stage: str) -> bool:
        return stage in self.plan.stages

    # each stage's work, queued once its input is there
    def start(self) -> None:
        first = next(s for s in STAGES if self._runs(s))
        if first == "objects":
            for src in self.plan.sources:
                self._submit(tasks.objects_task(src, self.cfg))
        elif first == "generate":
            for g, o in self.plan.pairs:
                self._submit(tasks.generate_task(g, self.sources[o], self.cfg, self.out))
        elif first == "label":
            for g, o in self.plan.pairs:
                self._submit(self._label_task(g, o))
        else:
            for o in self.plan.object_ids:
                self._submit_transfers(o)

    def _label_task(self, g: str, oid: str) -> Task:
        src = self.plan.generate_shards.get((g, oid)) or shard_path(self.out, "generate", g, oid)
        return tasks.label_task(g, oid, src, self.cfg, self.out)

    def _submit(self, task: Task) -> None:
        c = self.m.stages[task.stage]
        if c.started is None:
            c.started = time.monotonic()
        if task.output is not None:
            if output_complete(task):
                self._finished(TaskResult(task, value=task.output, skipped=True))
                return
            if remove_incomplete(task.output):  # damaged: moved aside, written again
                self.m.data.setdefault("moved_aside", []).append(str(task.output))
        self.ex.submit(dataclasses.replace(task, priority=PRIORITY[task.stage]))

    def _block(self, stage: str, key: str, why: str) -> None:
        c = self.m.stages[stage]
        c.blocked += 1
        c.failures.append({"pair": key, "error": why, "blocked": True})
        log.warning("%s %s not run: %s", stage, key, why)
        self._tick(stage)

    def _tick(self, stage: str, counted: bool = False) -> None:
        """Count one finished task; ``counted``: already in the bar's initial value."""
        c = self.m.stages[stage]
        if c.done + c.failed + c.blocked >= c.total:
            c.ended = time.monotonic()
            log.info("stage %s: %d of %d done (%d already complete), %d failed, %d blocked, "
                     "%.1f s of worker time", stage, c.done, c.total, c.skipped, c.failed,
                     c.blocked, c.task_seconds)
        if not counted:
            self.bar.update(1)
        self.bar.set_postfix_str(self._postfix(), refresh=False)
        self.m.write()

    def _postfix(self) -> str:
        parts = []
        for s in STAGES:
            c = self.m.stages[s]
            if not self._runs(s):
                continue
            txt = f"{s} {c.done}/{c.total}"
            if c.failed + c.blocked:
                txt += f" ({c.failed + c.blocked} failed)"
            parts.append(txt)
        return ", ".join(parts)

    def _finished(self, r: TaskResult) -> None:
        t = r.task
        c = self.m.stages[t.stage]
        c.task_seconds += r.duration
        if r.ok:
            c.done += 1
            c.skipped += int(r.skipped)
            if r.skipped:
                log.debug("%s %s: already complete", t.stage, t.key)
            else:
                log.info("%s %s: done in %.2f s on %s%s", t.stage, t.key, r.duration, r.worker,
                         f" after {r.tries} tries" if r.tries > 1 else "")
        else:
            if is_disk_full(r.exception):
                raise folder_error(self.out, r.exception)
            c.failed += 1
            c.failures.append({"pair": t.key, "error": r.error, "tries": r.tries})
            log.error("%s %s failed after %d tr%s: %s", t.stage, t.key, r.tries,
                      "y" if r.tries == 1 else "ies", r.error)
        self._tick(t.stage, counted=r.skipped)
        self._next(t, r.ok)

    def _next(self, t: Task, ok: bool) -> None:
        if t.stage == "objects":
            self._object_done(self.sources[t.key], ok)
        elif t.stage == "generate":
            g, oid = t.key.split("/", 1)
            if not self._runs("label"):
                return
            if ok:
                self._submit(self._label_task(g, oid))
            else:
                self._label_failed(g, oid, f"generate {t.key} failed")
        elif t.stage == "label":
            g, oid = t.key.split("/", 1)
            if not ok:
                self.labels_failed[oid].append(g)
            self._label_done(g, oid)

    def _object_done(self, src: Any, ok: bool) -> None:
        if not self._runs("generate"):
            return
        for g, oid in self.plan.pairs:
            if oid != src.id:
                continue
            if ok:
                self._submit(tasks.generate_task(g, src, self.cfg, self.out))
            else:
                self._block("generate", f"{g}/{oid}", f"object {oid} failed preparation")
                if self._runs("label"):
                    self._label_failed(g, oid, "object preparation failed")

    def _label_failed(self, g: str, oid: str, why: str) -> None:
        self._block("label", f"{g}/{oid}", why)
        self.labels_failed[oid].append(g)
        self._label_done(g, oid)

    def _label_done(self, g: str, oid: str) -> None:
        left = self.labels_left[oid]
        left.discard(g)
        if not left and self._runs("transfer"):
            self._submit_transfers(oid)

    def _submit_transfers(self, oid: str) -> None:
        failed = self.labels_failed[oid]
        for target in self.plan.targets:
            if failed:
                # a transfer shard made without every source would differ from a complete run's
                self._block("transfer", f"{target}/{oid}",
                            f"label of {', '.join(sorted(failed))} on {oid} failed")
            else:
                self._submit(tasks.transfer_task(target, oid, self.label_dir, self.cfg, self.out))

    def run(self) -> None:
        self.start()
        while self.ex.pending:
            self._finished(self.ex.next_done())
