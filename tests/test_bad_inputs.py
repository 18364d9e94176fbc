"""Bad inputs through the real command line: each gets one line on stderr, a non-zero exit,
no traceback, and leaves every file written before it as it was.

One module-wide folder holds a tiny generate run and a tiny label run (franka on the built-in
5 cm cube, two candidates) and the crafted inputs; every case runs ``mgg`` in a
subprocess and compares a snapshot of the whole folder before and after. The read-only and
full file systems are real tmpfs mounts (root only; skipped elsewhere, saying so).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import pytest

from mgg.io.shards import sign_shard

ROOT = Path(__file__).resolve().parent.parent
CUBE = ROOT / "objects" / "meshes" / "cube_5cm.obj"


def _mgg_command() -> list[str]:
    exe = Path(sys.executable).parent / "mgg"
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "mgg.cli.main"]


def _env(world: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(MGG_CACHE=str(world / "cache"), MUJOCO_GL="egl", PYTHONWARNINGS="ignore")
    env.pop("MGG_GRIPPERS", None)
    return env


def mgg(world: Path, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([*_mgg_command(), *args], cwd=world, env=_env(world), capture_output=True,
                          text=True, timeout=timeout)


def _try_mount(point: Path, readonly: bool) -> str:
    """Mount a 64 KiB tmpfs at ``point`` (read-only, or filled up); '' or why it cannot."""
    if os.geteuid() != 0 or not shutil.which("mount"):
        return "needs root and mount(8) for a real tmpfs"
    point.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(point)],
                       capture_output=True, text=True)
    if r.returncode:
        return f"mount -t tmpfs refused: {r.stderr.strip()}"
    if readonly:
        r = subprocess.run(["mount", "-o", "remount,ro", str(point)], capture_output=True, text=True)
        if r.returncode:
            return f"remount,ro refused: {r.stderr.strip()}"
    else:
        fd = os.open(point / "filler", os.O_WRONLY | os.O_CREAT, 0o644)
        try:
            while os.write(fd, b"\0" * 512):
                pass
        except OSError:  # ENOSPC: full
            pass
        finally:
            os.close(fd)
    return ""


@dataclass
class World:
    root: Path
    gen: Path  # a generate run folder
    lab: Path  # a label run folder
    skip: dict[str, str] = field(default_factory=dict)  # mount name -> why it is missing


def _edit_attrs(path: Path, **attrs) -> None:
    """Rewrite root attributes of a shard and sign it again, as a hostile writer would."""
    with h5py.File(path, "a") as f:
        for k, v in attrs.items():
            f.attrs[k] = v
    sign_shard(path)


def _flip(path: Path, at: float = 0.5, n: int = 256) -> None:
    raw = bytearray(path.read_bytes())
    i = int(len(raw) * at)
    raw[i:i + n] = bytes(b ^ 0x5A for b in raw[i:i + n])
    path.write_bytes(bytes(raw))


def _inputs(w: Path, gen: Path, lab: Path) -> None:
    """Every crafted bad input, written before the first snapshot."""
    shard = next((gen / "generate").rglob("*.h5"))

    (w / "binary.toml").write_bytes(b"\xff\xfe\x00\x01 not text \x89PNG")
    (w / "huge.toml").write_text("[planner]\nnum_candidates = 99999999999999999999\n")
    (w / "huge_float.toml").write_text("[planner]\nnum_candidates = 1e30\n")
    (w / "forever.toml").write_text("[simulation]\ntest_time = 1e9\n")
    (w / "unknown.toml").write_text("[planner]\nnum_candidate = 10\n")
    (w / "cone.toml").write_text("[simulation]\ncone = 'round'\n")
    (w / "release.toml").write_text("[simulation]\ntransfer_release = 'bogus'\n")
    (w / "onset.toml").write_text("[disturbance]\nonset_momentum = -1\n")
    (w / "onset_kind.toml").write_text("[disturbance]\nonset = 'early'\n")
    (w / "steady.toml").write_text("[simulation]\nsteady_band = 0\n")
    (w / "syntax.toml").write_text("[planner\nnum_candidates = 10\n")
    (w / "afile").write_text("a file, not a folder\n")

    def index_set(name: str, doc: object) -> None:
        d = w / name
        d.mkdir()
        shutil.copy(CUBE, d / "cube.obj")
        (d / "index.json").write_text(doc if isinstance(doc, str) else json.dumps(doc))

    index_set("trav_set", {"objects": [{"id": "../../../escaped", "file": "cube.obj"}]})
    index_set("dot_set", {"objects": [{"id": ".hidden", "file": "cube.obj"}]})
    index_set("slash_set", {"objects": [{"id": "a/b", "file": "cube.obj"}]})
    index_set("noobjects_set", {"name": "x"})
    index_set("notjson_set", "{not json")
    index_set("outside_set", {"objects": [{"id": "cube", "file": "../afile"}]})
    (w / "clash_set").mkdir()
    shutil.copy(CUBE, w / "clash_set" / "tasse été.obj")
    shutil.copy(CUBE, w / "clash_set" / "tasse_été.obj")
    (w / "tiny_set").mkdir()
    verts = "\n".join(f"v {x * 1e-5} {y * 1e-5} {z * 1e-5}" for x in (0, 1) for y in (0, 1) for z in (0, 1))
    (w / "tiny_set" / "speck.obj").write_text(verts + "\nf 1 2 4\nf 1 4 3\nf 5 7 8\nf 5 8 6\n"
                                              "f 1 5 6\nf 1 6 2\nf 3 4 8\nf 3 8 7\nf 1 3 7\n"
                                              "f 1 7 5\nf 2 6 8\nf 2 8 4\n")
    (w / "empty_folder").mkdir()

    for name, attrs in (("pwned_gen", {"object_id": "../../../../pwned"}),
                        ("slash_gen", {"gripper": "../franka"})):
        d = w / name / "generate" / "franka"
        d.mkdir(parents=True)
        shutil.copy(shard, d / shard.name)
        _edit_attrs(d / shard.name, **attrs)
    (w / "out").mkdir()
    (w / "out" / "pwned.h5").write_text("a file the user keeps\n")

    for name, src in (("corrupt_lab", lab), ("corrupt_gen", gen), ("corrupt_tr", w / "tr")):
        shutil.copytree(src, w / name)
        for p in (w / name).rglob("*.h5"):
            _flip(p)

    # a generate run made on another version of the mesh than the one there now
    changed = w / "changed_mesh"
    shutil.copytree(gen, changed)
    for p in (changed / "generate").rglob("*.h5"):
        with h5py.File(p, "a") as f:
            del f["object/content_hash"]
            f["object/content_hash"] = "0" * 64
        sign_shard(p)


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> World:
    w = tmp_path_factory.mktemp("bad_inputs")
    (w / "cube_set").mkdir()
    shutil.copy(CUBE, w / "cube_set" / "cube.obj")
    gen, lab = w / "gen", w / "lab"
    r = mgg(w, "generate", "--grippers", "franka", "--objects", "cube_5cm", "--num", "2",
            "--jobs", "1", "--out", str(gen), "--no-progress", timeout=300)
    assert r.returncode == 0, r.stderr
    r = mgg(w, "label", str(gen), "--out", str(lab), "--jobs", "1", "--no-progress", timeout=300)
    assert r.returncode == 0, r.stderr
    r = mgg(w, "transfer", str(lab), "--out", str(w / "tr"), "--jobs", "1", "--min-fall-time", "0",
            "--no-progress", timeout=300)
    assert r.returncode == 0, r.stderr
    _inputs(w, gen, lab)
    world = World(w, gen, lab)
    try:
        for name, ro in (("ro", True), ("full", False)):
            why = _try_mount(w / name, ro)
            if why:
                world.skip[name] = why
        yield world
    finally:
        for name in ("ro", "full"):
            if (w / name).is_mount():
                subprocess.run(["umount", str(w / name)], check=False)


def _snapshot(root: Path) -> dict[str, str]:
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file() and not p.is_symlink():
            out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


# (case id, arguments with {w} for the folder, a piece of the expected line, mount it needs)
CASES = [
    ("threads-negative", ["run", "-c", "quick", "--threads", "-1", "--out", "{w}/new"],
     "-1 is not in the range 0<=x<=1024", ""),
    ("transfer-release-unknown", ["run", "-c", "{w}/release.toml", "--out", "{w}/new"],
     "simulation.transfer_release = 'bogus' is not allowed", ""),
    ("onset-momentum-negative", ["run", "-c", "{w}/onset.toml", "--out", "{w}/new"],
     "disturbance.onset_momentum = -1.0 is out of range", ""),
    ("onset-unknown", ["run", "-c", "{w}/onset_kind.toml", "--out", "{w}/new"],
     "disturbance.onset = 'early' is not allowed", ""),
    ("steady-band-zero", ["run", "-c", "{w}/steady.toml", "--out", "{w}/new"],
     "simulation.steady_band = 0", ""),
    ("seed-text", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--seed", "text",
                   "--out", "{w}/new"], "'text' is not a valid integer", ""),
    ("seed-negative", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--seed", "-1",
                       "--out", "{w}/new"], "run.seed = -1 is out of range", ""),
    ("num-float-text", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--num",
                        "1e3", "--out", "{w}/new"], "'1e3' is not a valid integer", ""),
    ("num-zero", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--num", "0",
                  "--out", "{w}/new"], "planner.num_candidates = 0 is out of range", ""),
    ("num-huge", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--num",
                  "99999999999999999999", "--out", "{w}/new"], "num_candidates", ""),
    ("jobs-negative", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--jobs", "-1",
                       "--out", "{w}/new"], "executor.jobs = -1 is out of range", ""),
    ("out-is-a-file", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--out",
                       "{w}/afile"], "is a file", ""),
    ("unknown-gripper", ["generate", "--grippers", "frankaa", "--objects", "{w}/cube_set", "--out",
                         "{w}/new"], "did you mean 'franka'", ""),
    ("empty-grippers", ["generate", "--grippers", ",", "--objects", "{w}/cube_set", "--out",
                        "{w}/new"], "--grippers is empty", ""),
    ("unknown-object", ["generate", "--grippers", "franka", "--objects", "cube_5cmm", "--out",
                        "{w}/new"], "unknown object 'cube_5cmm'", ""),
    ("config-binary", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--config",
                       "{w}/binary.toml", "--out", "{w}/new"], "not a TOML text file", ""),
    ("config-num-huge", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--config",
                         "{w}/huge.toml", "--out", "{w}/new"], "planner.num_candidates", ""),
    ("config-num-huge-float", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set",
                               "--config", "{w}/huge_float.toml", "--out", "{w}/new"],
     "planner.num_candidates", ""),
    ("config-test-time", ["run", "{w}/forever.toml", "--out", "{w}/new"],
     "simulation.test_time = 1000000000.0 is out of range", ""),
    ("config-unknown-key", ["run", "{w}/unknown.toml", "--out", "{w}/new"],
     "did you mean 'num_candidates'", ""),
    ("config-bad-choice", ["run", "{w}/cone.toml", "--out", "{w}/new"], "simulation.cone = 'round'", ""),
    ("config-syntax", ["run", "{w}/syntax.toml", "--out", "{w}/new"], "not valid TOML", ""),
    ("config-missing", ["run", "{w}/nosuch.toml", "--out", "{w}/new"], "not found", ""),
    ("run-config-binary", ["run", "{w}/binary.toml", "--out", "{w}/new"], "not a TOML text file", ""),
    ("index-traversal", ["generate", "--grippers", "franka", "--objects", "{w}/trav_set", "--out",
                         "{w}/trav/a/b"], "'../../../escaped' is not a plain name", ""),
    ("index-dot-id", ["generate", "--grippers", "franka", "--objects", "{w}/dot_set", "--out",
                      "{w}/new"], "starts with '.'", ""),
    ("index-no-objects", ["generate", "--grippers", "franka", "--objects", "{w}/noobjects_set",
                          "--out", "{w}/new"], 'has no "objects" list', ""),
    ("index-not-json", ["objects", "list", "{w}/notjson_set"], "cannot read the set index", ""),
    ("index-file-outside", ["objects", "list", "{w}/outside_set"], "is not inside the set folder", ""),
    ("name-clash", ["objects", "list", "{w}/clash_set"], "tasse été.obj", ""),
    ("tiny-object", ["objects", "show", "speck", "--set", "{w}/tiny_set", "--out", "{w}/speck.png"],
     "under 2 mm", ""),
    ("missing-set", ["objects", "list", "{w}/nosuch_set"], "not found", ""),
    ("shard-object-traversal", ["label", "{w}/pwned_gen", "--out", "{w}/out/a/b"],
     "'../../../../pwned' is not a plain name", ""),
    ("shard-gripper-traversal", ["label", "{w}/slash_gen", "--out", "{w}/out/c"],
     "gripper '../franka' is not a plain name", ""),
    ("label-on-label-run", ["label", "{w}/lab", "--out", "{w}/new"], "no generate shards", ""),
    ("label-on-empty-folder", ["label", "{w}/empty_folder", "--out", "{w}/new"],
     "no generate shards", ""),
    ("label-missing-folder", ["label", "{w}/nosuch", "--out", "{w}/new"], "does not exist", ""),
    ("label-corrupt-generate", ["label", "{w}/corrupt_gen", "--out", "{w}/new"], "corrupt shard", ""),
    ("label-mesh-changed", ["label", "{w}/changed_mesh", "--out", "{w}/new"],
     "--allow-mesh-change", ""),
    ("stats-corrupt-label", ["stats", "{w}/corrupt_lab"], "corrupt shard", ""),
    ("show-corrupt-label", ["show", "{w}/corrupt_lab/label/franka/cube_5cm.h5", "--out",
                            "{w}/g.png"], "corrupt shard", ""),
    ("show-index-out-of-range", ["show", "{w}/lab/label/franka/cube_5cm.h5", "--index", "99", "--out",
                                 "{w}/g.png"], "99 is out of range", ""),
    ("transfer-corrupt-label", ["transfer", "{w}/corrupt_lab", "--out", "{w}/new"], "corrupt shard", ""),
    ("transfer-matrix-corrupt", ["transfer-matrix", "{w}/corrupt_tr"], "corrupt shard", ""),
    ("transfer-nothing-held", ["transfer", "{w}/lab", "--out", "{w}/new", "--min-fall-time", "5"],
     "nothing to transfer", ""),
    ("other-config-in-folder", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set",
                                "--num", "3", "--out", "{w}/gen"], "another configuration", ""),
    ("unknown-command", ["generat"], "No such command 'generat'", ""),
    ("cli-gripper-traversal", ["generate", "--grippers", "../franka", "--objects", "cube_5cm",
                               "--out", "{w}/new"], "unknown gripper '../franka'", ""),
    ("cli-object-traversal", ["generate", "--grippers", "franka", "--objects", "../cube_5cm",
                              "--out", "{w}/new"], "unknown object '../cube_5cm'", ""),
    ("cli-target-traversal", ["transfer", "{w}/lab", "--targets", "../../x", "--out", "{w}/new"],
     "unknown gripper '../../x'", ""),
    ("run-seed-negative", ["run", "quick", "--seed", "-1", "--out", "{w}/new"],
     "run.seed = -1 is out of range", ""),
    ("index-id-with-slash", ["objects", "list", "{w}/slash_set"], "contains a path separator", ""),
    ("generate-read-only", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--num",
                            "2", "--out", "{w}/ro/run"], "Read-only file system", "ro"),
    ("label-read-only", ["label", "{w}/gen", "--out", "{w}/ro/run"], "Read-only file system", "ro"),
    ("generate-disk-full", ["generate", "--grippers", "franka", "--objects", "{w}/cube_set", "--num",
                            "2", "--out", "{w}/full/run"], "disk full", "full"),
    ("label-disk-full", ["label", "{w}/gen", "--out", "{w}/full/run"], "disk full", "full"),
]


def test_the_table_covers_enough_kinds():
    assert len({c[0] for c in CASES}) == len(CASES) >= 30


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input(world, case):
    name, args, expected, needs = case
    if needs and needs in world.skip:
        pytest.skip(f"no {needs} file system: {world.skip[needs]}")
    w = world.root
    before = _snapshot(w)
    r = mgg(w, *[a.replace("{w}", str(w)) for a in args])
    after = _snapshot(w)
    lines = r.stderr.splitlines()
    assert r.returncode != 0, (name, r.stdout, r.stderr)
    assert len(lines) == 1, (name, r.stderr)
    assert lines[0].startswith("mgg: error: "), (name, r.stderr)
    assert "Traceback" not in r.stderr + r.stdout
    assert expected in lines[0], (name, lines[0])
    changed = [k for k in before if after.get(k) != before[k]]
    assert not changed, (name, changed)
    assert not (w / "trav" / "a" / "escaped.h5").exists() and not (w / "escaped.h5").exists()
    assert (w / "out" / "pwned.h5").read_text() == "a file the user keeps\n"
    assert not np.any([p.name == "pwned.h5" for p in w.rglob("pwned.h5") if p.parent != w / "out"])
