"""The ``mgg`` command line. Commands parse options, build the config, call a pipeline function."""

from __future__ import annotations

import logging
import sys

import click

from mgg import __version__
from mgg.errors import MggError


class MggGroup(click.Group):
    """A click group that turns library errors, click's usage errors and failed reads or
    writes into one line on stderr (``mgg: error: ...``) and a non-zero exit."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except MggError as e:
            _fail(str(e), 2)
        except BrokenPipeError:  # `mgg ... | head`: the reader left; nothing to say
            sys.exit(1)
        except OSError as e:  # a read-only or full file system, a permission, a missing file
            _fail(_os_error_line(e), 1)

    def main(self, *args, **kwargs):
        kwargs["standalone_mode"] = False
        try:
            rv = super().main(*args, **kwargs)
        except click.UsageError as e:
            if type(e).__name__ == "NoArgsIsHelpError" and e.ctx is not None:  # `mgg` alone
                click.echo(e.ctx.get_help())
                sys.exit(0)
            where = f" (see `{e.ctx.command_path} --help`)" if e.ctx is not None else ""
            _fail(e.format_message().replace("\n", " ") + where, e.exit_code)
        except click.ClickException as e:
            _fail(e.format_message().replace("\n", " "), e.exit_code)
        except click.Abort:
            _fail("aborted", 130)
        sys.exit(rv if isinstance(rv, int) else 0)


def _fail(message: str, code: int):
    click.echo(f"mgg: error: {message}", err=True)
    sys.exit(code)


def _os_error_line(e: OSError) -> str:
    """One line for an OSError: the file, what went wrong, what to do."""
    import errno

    where = f"{e.filename}: " if e.filename else ""
    what = e.strerror or str(e)
    fix = {errno.EROFS: "the file system is read-only; choose another --out",
           errno.ENOSPC: "the disk is full; free space and run the same command again",
           errno.EDQUOT: "over the disk quota; free space and run the same command again",
           errno.EACCES: "permission denied; choose another folder or fix its permissions",
           errno.ENOENT: "no such file or folder"}.get(e.errno or 0, "")
    return f"{where}{what}" + (f" ({fix})" if fix and fix != what.lower() else "")


@click.group(cls=MggGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="mgg")
@click.option("-v", "--verbose", count=True, help="More log output (-vv for debug).")
@click.option("-q", "--quiet", is_flag=True, help="Only warnings and errors.")
def cli(verbose: int, quiet: bool) -> None:
    """mgg: physics-labelled grasp datasets for many robot grippers, built in MuJoCo.

    Example: mgg run quick --out runs/quick
    """
    level = logging.WARNING if quiet else (logging.DEBUG if verbose > 1 else logging.INFO)
    # mgg's own loggers at the chosen level; other libraries' only from -vv on
    logging.basicConfig(format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    logging.getLogger().setLevel(logging.DEBUG if verbose > 1 else logging.WARNING)
    logging.getLogger("mgg").setLevel(level)


# Commands, one module each.
from mgg.cli.generate import generate_cmd  # noqa: E402
from mgg.cli.grippers import grippers  # noqa: E402
from mgg.cli.interop import export_cmd, export_scene_cmd, import_group  # noqa: E402
from mgg.cli.label import label_cmd  # noqa: E402
from mgg.cli.objects import objects  # noqa: E402
from mgg.cli.run import run_cmd  # noqa: E402
from mgg.cli.show import show_cmd  # noqa: E402
from mgg.cli.stats import stats_cmd  # noqa: E402
from mgg.cli.transfer import transfer_cmd, transfer_matrix_cmd  # noqa: E402
from mgg.cli.view import view_cmd  # noqa: E402

for _command in (grippers, objects, generate_cmd, label_cmd, transfer_cmd, transfer_matrix_cmd,
                 stats_cmd, show_cmd, run_cmd, import_group, export_cmd, export_scene_cmd, view_cmd):
    cli.add_command(_command)


def main() -> None:
    """Console-script entry point."""
    try:
        cli(standalone_mode=True)
    except MggError as e:  # raised outside a command's invoke (e.g. in a callback)
        click.echo(f"mgg: error: {e}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
