import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from mgg import __version__
from mgg.cli.main import cli


def test_version_and_help():
    r = CliRunner().invoke(cli, ["--version"])
    assert r.exit_code == 0 and __version__ in r.output
    r = CliRunner().invoke(cli, ["--help"])
    assert r.exit_code == 0 and "Usage" in r.output


def test_unknown_command_and_option_fail_without_traceback():
    for args in (["no-such-command"], ["--no-such-option"]):
        p = subprocess.run([sys.executable, "-m", "mgg.cli.main", *args], capture_output=True, text=True)
        assert p.returncode != 0
        assert "Traceback" not in p.stderr and p.stderr.startswith("mgg: error: ")


def test_import_mgg_has_no_heavy_imports():
    code = ("import sys, mgg, mgg.config, mgg.io.shards, mgg.data, mgg.cli.main; "
            "bad = [m for m in ('mujoco', 'coacd', 'ray', 'trimesh') if m in sys.modules]; "
            "print(','.join(bad))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "", f"importing mgg pulled in: {p.stdout}"


def _commands(group, prefix=()):
    import click

    for name, cmd in sorted(group.commands.items()):
        yield (*prefix, name), cmd
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, (*prefix, name))


def test_one_convention_for_every_command():
    """-c/--config wherever a config is read, --jobs = worker processes, one --size WxH, an
    example in every --help."""
    import click

    runner = CliRunner()
    for path, cmd in _commands(cli):
        r = runner.invoke(cli, [*path, "--help"])
        assert r.exit_code == 0 and "Example: mgg " in r.output, f"mgg {' '.join(path)} --help"
        opts = {p.name: p for p in cmd.params if isinstance(p, click.Option)}
        if "config" in opts:
            assert set(opts["config"].opts) == {"-c", "--config"}, path
        if "jobs" in opts:
            assert "--jobs" in opts["jobs"].opts and "process" in opts["jobs"].help.lower(), path
        assert not {"width", "height"} & set(opts), f"mgg {' '.join(path)}: use --size WxH"
        if "size" in opts:
            assert opts["size"].metavar == "WxH", path


def test_size_option_one_error_line(tmp_path):
    p = subprocess.run([sys.executable, "-m", "mgg.cli.main", "grippers", "show", "franka",
                        "--out", str(tmp_path / "f.png"), "--size", "12xbig"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.startswith("mgg: error: --size '12xbig'")
    assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "f.png").exists()


def test_stage_results_printed_once(tmp_path):
    """At the default verbosity a written file is named once, not once by the log and again
    by the command."""
    from mgg.io.shards import shard_path, write_shard

    sys.path.insert(0, str(Path(__file__).parent))
    from conftest import make_shard_data

    write_shard(shard_path(tmp_path, "label", "franka", "cube_5cm"),
                make_shard_data("label", "franka", "cube_5cm", n=8))
    p = subprocess.run([sys.executable, "-m", "mgg.cli.main", "stats", str(tmp_path)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    out = p.stdout + p.stderr
    assert out.count("table2.md") == 1 and "INFO" not in out
