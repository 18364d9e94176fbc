import subprocess
import sys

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
