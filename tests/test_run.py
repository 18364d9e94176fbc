"""`mgg run` and its executors: end to end, kill-and-resume equality, Ray equal to local."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mgg.io.shards import is_complete, read_shard, shard_path, write_shard
from mgg.pipeline.executors import LocalExecutor, Task, map_tasks

sys.path.insert(0, str(Path(__file__).parent))
from conftest import make_shard_data  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


# ------------------------------------------------------------------- real tasks for executors


def write_seeded_shard(path: str, object_id: str, seed: int) -> str:
    """A real task: build a seeded shard and write it atomically (module level: picklable)."""
    write_shard(path, make_shard_data(object_id=object_id, seed=seed))
    return path


def flaky_write(path: str, marker: str, how: str) -> str:
    """Fails on its first try (raises, or kills its worker), then writes the shard."""
    if not os.path.exists(marker):
        Path(marker).write_text("tried")
        if how == "die":
            os._exit(3)
        raise RuntimeError("transient failure")
    return write_seeded_shard(path, "flaky", 7)


def write_to_full_disk(path: str) -> str:
    """Writes to /dev/full: a real ENOSPC, as a full disk gives."""
    with open("/dev/full", "w") as fh:
        fh.write("x" * 4096)
        fh.flush()
    return path


def _shard_tasks(out: Path, n: int) -> list[Task]:
    tasks = []
    for i in range(n):
        p = shard_path(out, "generate", "franka", f"obj{i}")
        tasks.append(Task("generate", f"franka/obj{i}", write_seeded_shard, (str(p), f"obj{i}", i), p))
    return tasks


def test_local_executor_runs_skips_and_retries(tmp_path):
    tasks = _shard_tasks(tmp_path, 4)
    with LocalExecutor(jobs=2, retries=1) as ex:
        first = list(map_tasks(ex, tasks))
        assert sorted(r.task.key for r in first) == sorted(t.key for t in tasks)
        assert all(r.ok and not r.skipped for r in first)
        assert all(is_complete(t.output) for t in tasks)
        again = list(map_tasks(ex, tasks))
        assert all(r.skipped for r in again)

        # a damaged shard is not "complete": it is removed and written again
        tasks[0].output.write_bytes(b"not hdf5")
        redo = {r.task.key: r for r in map_tasks(ex, tasks)}
        assert not redo["franka/obj0"].skipped and redo["franka/obj0"].ok
        assert is_complete(tasks[0].output)

        # a raising task and a task whose worker dies are both retried in a fresh pool
        for how in ("raise", "die"):
            p = tmp_path / f"flaky_{how}.h5"
            t = Task("generate", f"flaky/{how}", flaky_write,
                     (str(p), str(tmp_path / f"marker_{how}"), how), p)
            (r,) = map_tasks(ex, [t])
            assert r.ok and r.tries == 2, (how, r)
            assert read_shard(p).object_id == "flaky"


def test_queued_tasks_run_by_priority(tmp_path):
    import dataclasses

    tasks = _shard_tasks(tmp_path, 5)
    tasks = [dataclasses.replace(t, priority=3) for t in tasks[:4]] + [tasks[4]]  # last: urgent
    with LocalExecutor(jobs=1) as ex:  # one worker: two tasks in the pool, the rest queued
        for t in tasks:
            ex.submit(t)
        order = [ex.next_done().task.key for _ in tasks]
    assert order == ["franka/obj0", "franka/obj1", "franka/obj4", "franka/obj2", "franka/obj3"]


def test_local_executor_reports_failures_without_stopping(tmp_path):
    from mgg.errors import ShardError

    bad = Task("label", "franka/missing", read_shard, (str(tmp_path / "missing.h5"),))
    good = _shard_tasks(tmp_path, 1)
    with LocalExecutor(jobs=1, retries=3) as ex:
        results = {r.task.key: r for r in map_tasks(ex, [bad, *good])}
    assert results["franka/obj0"].ok
    r = results["franka/missing"]
    # an MggError is deterministic: it fails once, with its one-line message, and is not retried
    assert not r.ok and r.tries == 1 and isinstance(r.exception, ShardError)
    assert "missing.h5: no such shard" in r.error


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
def test_full_disk_is_not_retried_and_is_one_clear_line(tmp_path):
    from mgg.pipeline.executors import is_disk_full
    from mgg.pipeline.folder import folder_error

    with LocalExecutor(jobs=1, retries=3) as ex:
        (r,) = map_tasks(ex, [Task("generate", "franka/x", write_to_full_disk, ("x",))])
    assert not r.ok and r.tries == 1 and is_disk_full(r.exception)
    msg = str(folder_error(tmp_path, r.exception))
    assert "disk full" in msg and str(tmp_path) in msg and "\n" not in msg


def test_unwritable_output_folder_is_one_line_error(tmp_path):
    from mgg.cli.main import cli

    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    res = CliRunner().invoke(cli, ["run", "quick", "--out", str(blocker / "run"), "--no-progress"])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "cannot write to output folder" in lines[0], res.output
    assert "Traceback" not in res.output


def test_second_run_into_a_busy_folder_is_refused(tmp_path):
    from mgg.cli.main import cli
    from mgg.pipeline.folder import RunLock

    with RunLock(tmp_path):  # as a live run holds it
        res = CliRunner().invoke(cli, ["run", "quick", "--out", str(tmp_path), "--no-progress"])
    assert res.exit_code == 2
    assert "another mgg run" in res.output and len(res.output.strip().splitlines()) == 1


def _ray():
    try:
        import ray
    except ImportError:
        pytest.skip("ray is not installed (pip install 'mgg[ray]')")
    return ray


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray instance started by the test (2 CPUs), shut down afterwards."""
    ray = _ray()
    if not ray.is_initialized():
        # Ray workers do not inherit the driver's sys.path: let them import this test module
        path = os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                 configure_logging=False, runtime_env={"env_vars": {"PYTHONPATH": path}})
    yield ray
    ray.shutdown()


def test_ray_executor_equals_local_on_shard_tasks(tmp_path, local_ray):
    from mgg.pipeline.executors import RayExecutor

    with LocalExecutor(jobs=2) as ex:
        list(map_tasks(ex, _shard_tasks(tmp_path / "local", 3)))
    ex = RayExecutor(retries=1)
    try:
        results = list(map_tasks(ex, _shard_tasks(tmp_path / "ray", 3)))
        p = tmp_path / "flaky.h5"
        (flaky,) = map_tasks(ex, [Task("generate", "flaky/raise", flaky_write,
                                       (str(p), str(tmp_path / "marker"), "raise"), p)])
    finally:
        ex.close()
    assert all(r.ok for r in results) and flaky.ok and flaky.tries == 2
    _assert_same_shards(tmp_path / "local", tmp_path / "ray")


# ----------------------------------------------------------------------------- helpers


def _shards(root: Path) -> dict[str, Path]:
    return {str(p.relative_to(root)): p for p in sorted(root.glob("*/*/*.h5"))
            if p.parts[-3] in ("generate", "label", "transfer")}


def _assert_same_shards(a: Path, b: Path) -> None:
    sa, sb = _shards(a), _shards(b)
    assert sa.keys() == sb.keys() and sa, (sorted(sa), sorted(sb))
    for name in sa:
        da, db = read_shard(sa[name]), read_shard(sb[name])
        assert da.grasps.keys() == db.grasps.keys(), name
        for k in da.grasps:
            x, y = da.grasps[k], db.grasps[k]
            if x.dtype.kind in "fc":
                np.testing.assert_array_equal(x, y, err_msg=f"{name} {k}")
            else:
                assert list(x) == list(y), f"{name} {k}"
        assert da.joint_names == db.joint_names and da.seed == db.seed, name


# ------------------------------------------------------------------------- the whole pipeline

TINY = """
[run]
grippers = ["franka", "fetch"]
objects = "builtin"
object_ids = ["cube_5cm", "can"]
seed = 3

[planner]
num_candidates = 12
chains = 32
steps = 100

[simulation]
test_time = 1.0

[transfer]
per_pair = 4
min_fall_time = 1.0

[executor]
jobs = 2
retries = 1
"""


@pytest.fixture(scope="module")
def tiny_config(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("cfg")
    p = d / "tiny.toml"
    # a fresh object cache: objects prepared by this checkout's code, not by an older one
    p.write_text(TINY + f'\n[objects]\ncache_dir = "{d / "cache"}"\n')
    return p


@pytest.fixture(scope="module")
def reference_run(tiny_config, tmp_path_factory) -> Path:
    """The tiny run, uninterrupted, through the CLI (click's CliRunner)."""
    from mgg.cli.main import cli

    out = tmp_path_factory.mktemp("reference")
    res = CliRunner().invoke(cli, ["run", str(tiny_config), "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "complete:" in res.output
    return out


def test_run_end_to_end_writes_every_shard_manifest_log_and_stats(reference_run):
    out = reference_run
    for stage, n in (("generate", 4), ("label", 4), ("transfer", 4)):
        shards = sorted((out / stage).glob("*/*.h5"))
        assert len(shards) == n, (stage, shards)
        assert all(is_complete(p) for p in shards)
    lab = read_shard(shard_path(out, "label", "franka", "cube_5cm"))
    assert lab.num_grasps > 0 and "seed = 3" in lab.config
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "complete" and m["seed"] == 3
    assert m["config"]["planner"]["num_candidates"] == 12
    assert {"mgg", "mujoco", "numpy", "h5py"} <= set(m["packages"])
    for stage in ("objects", "generate", "label", "transfer", "stats"):
        st = m["stages"][stage]
        assert st["done"] == st["total"] and st["failed"] == st["blocked"] == 0, (stage, st)
        assert st["wall_seconds"] is not None
    assert m["attempts"][-1]["status"] == "complete"
    from mgg.config import load_config

    assert load_config(out / "config.toml").run.seed == 3
    log = (out / "run.log").read_text()
    assert "label franka/cube_5cm: done in" in log and "stage transfer:" in log
    assert (out / "stats" / "table2.md").is_file()
    assert (out / "stats" / "transfer_matrix.csv").is_file()
    assert not list(out.rglob("*.tmp"))


def test_rerun_skips_everything_and_refuses_another_config(reference_run, tiny_config, tmp_path):
    from mgg.cli.main import cli

    before = {p: p.stat().st_mtime_ns for p in _shards(reference_run).values()}
    res = CliRunner().invoke(cli, ["run", str(tiny_config), "--out", str(reference_run),
                                   "--no-progress", "--jobs", "1"])
    assert res.exit_code == 0, res.output
    assert {p: p.stat().st_mtime_ns for p in _shards(reference_run).values()} == before
    m = json.loads((reference_run / "manifest.json").read_text())
    assert m["stages"]["label"]["skipped"] == 4 and len(m["attempts"]) == 2

    res = CliRunner().invoke(cli, ["run", str(tiny_config), "--out", str(reference_run),
                                   "--no-progress", "--seed", "4"])
    assert res.exit_code == 2
    assert "run.seed: 3 -> 4" in res.output and len(res.output.strip().splitlines()) == 1


def _start_run(config: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mgg.cli.main", "run", str(config), "--out",
                             str(out), "--no-progress"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for(out: Path, pattern: str, proc: subprocess.Popen, timeout: float = 120) -> None:
    t0 = time.monotonic()
    while not list(out.glob(pattern)):
        if proc.poll() is not None:
            pytest.fail(f"run ended before {pattern} appeared: {proc.communicate()}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            proc.communicate()
            pytest.fail(f"no {pattern} after {timeout} s")
        time.sleep(0.05)


def test_sigkill_and_rerun_equals_uninterrupted_run(reference_run, tiny_config, tmp_path):
    out = tmp_path / "killed"
    # kill three times: while generating, labelling and transferring (after each's first shard)
    for pattern in ("generate/*/*.h5", "label/*/*.h5", "transfer/*/*.h5"):
        proc = _start_run(tiny_config, out)
        _wait_for(out, pattern, proc)
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)  # reaps it and closes its pipes
        # whatever is under a final name is a complete shard; temporaries are dot-files
        for p in out.rglob("*.h5"):
            assert is_complete(p), p
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "running"  # what the killed run last wrote: not to be trusted
    # a writer killed mid-write leaves a temporary beside the shards: the rerun removes it
    stale = out / "label" / "franka" / ".can.h5.99999.tmp"
    stale.parent.mkdir(parents=True, exist_ok=True)
    stale.write_bytes(b"half a shard")
    proc = _start_run(tiny_config, out)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    _assert_same_shards(reference_run, out)
    assert not list(out.rglob("*.tmp"))
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "complete"
    statuses = [a["status"] for a in m["attempts"]]
    assert len(statuses) == 4 and statuses[:2] == ["killed", "killed"], statuses
    assert statuses[-1] == "complete"  # (the third may have finished before its kill landed)


def test_ctrl_c_stops_cleanly_with_a_resume_line(tiny_config, tmp_path):
    out = tmp_path / "interrupted"
    proc = _start_run(tiny_config, out)
    _wait_for(out, "generate/*/*.h5", proc)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    last = stderr.strip().splitlines()[-1]
    assert last.startswith("mgg: interrupted") and f"mgg run {tiny_config} --out {out}" in last
    assert "Traceback" not in stderr
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"


STOPPER = """
import os, signal, sys
from mgg.cli.running import _stop_on_signals
try:
    with _stop_on_signals():
        exec("os.kill(os.getpid(), signal.SIGINT)\\nfor _ in range(10 ** 6): pass")
except KeyboardInterrupt:
    sys.exit(130)
sys.exit(1)
"""


def test_a_stop_inside_exec_code_still_exits_130(tmp_path):
    # CPython ends a `python -m` process by SIGINT, whatever status it exits with, once a bare
    # KeyboardInterrupt has left code run from a string (dataclasses and lazy imports run such
    # code), even if it is caught later: a Ctrl-C that lands there must still exit 130
    (tmp_path / "stopper.py").write_text(STOPPER)
    proc = subprocess.run([sys.executable, "-m", "stopper"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 130, (proc.returncode, proc.stderr)


@pytest.fixture
def small_disk(tmp_path):
    """A 160 kB tmpfs (needs root and mount rights; skipped otherwise), unmounted afterwards."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip("a full-disk test needs root to mount a small tmpfs")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=160k", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_full_disk_stops_the_run_with_one_line(tiny_config, small_disk):
    out = small_disk / "run"
    proc = _start_run(tiny_config, out)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 2, stderr
    assert stderr.strip().splitlines() == [
        f"mgg: error: disk full writing to {out}; free space and run the same command again "
        "to resume"]
    for p in out.rglob("*.h5"):  # what made it to a final name is whole
        assert is_complete(p), p


def test_ray_run_equals_local_run(reference_run, tiny_config, tmp_path, local_ray):
    from mgg.config import load_config, override
    from mgg.pipeline.run import run_pipeline

    # no cache configured: on Ray the objects are prepared once into <out>/cache, the shared
    # storage every worker reads them from
    cfg = override(load_config(tiny_config), executor__kind="ray", objects__cache_dir="")
    res = run_pipeline(cfg, tmp_path / "ray", progress=False)
    assert res.manifest["status"] == "complete" and res.failed == 0
    assert res.manifest["attempts"][-1]["executor"] == "ray"
    assert list((tmp_path / "ray" / "cache").rglob("*.npz"))
    _assert_same_shards(reference_run, tmp_path / "ray")


@pytest.mark.slow
def test_quick_config_end_to_end(tmp_path):
    """`mgg run quick` as the README's first command runs it (about 9 minutes on 2 busy cores)."""
    from mgg.cli.main import cli

    out = tmp_path / "quick"
    res = CliRunner().invoke(cli, ["run", "quick", "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    m = json.loads((out / "manifest.json").read_text())
    assert m["status"] == "complete"
    assert [m["stages"][s]["done"] for s in ("generate", "label", "transfer")] == [12, 12, 12]
    assert "gripper" in res.output and "Transfer success rates" in res.output
