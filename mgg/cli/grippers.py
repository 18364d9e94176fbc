"""``mgg grippers list|check|show|import``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from mgg.cli.options import size_option


@click.group()
def grippers() -> None:
    """The gripper library: list, check, render and import grippers.

    Example: mgg grippers list
    """


@grippers.command("list")
@click.option("--user-dir", "user_dirs", multiple=True, type=click.Path(file_okay=False, path_type=Path),
              help="Extra user grippers directory (default: $MGG_GRIPPERS or ~/.local/share/mgg/grippers).")
def list_cmd(user_dirs: tuple[Path, ...]) -> None:
    """Name, fingers, degrees of freedom, driven joints and folder of every gripper.

    Example: mgg grippers list
    """
    from mgg.grippers.registry import find_grippers
    from mgg.grippers.spec import load_spec

    found = find_grippers(user_dirs or None)
    rows = [("name", "fingers", "dof", "driven", "folder")]
    for name, folder in found.items():
        try:
            s = load_spec(folder)
            rows.append((name, str(s.fingers), str(len(s.joints)), str(len(s.driven_joints)), str(folder)))
        except Exception as e:  # a broken user gripper must not hide the others
            rows.append((name, "?", "?", "?", f"{folder} (broken spec: {e})"))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    for r in rows:
        click.echo("  ".join(c.ljust(w) for c, w in zip(r[:4], widths, strict=True)) + "  " + r[4])


@grippers.command("check")
@click.argument("names", nargs=-1, required=True)
@click.option("--no-hold", is_flag=True, help="Skip the hold test (the labeller's fall-off test on "
              "the 0.5 kg check box at every check interval).")
def check_cmd(names: tuple[str, ...], no_hold: bool) -> None:
    """Check grippers by NAME or folder PATH ('all' for every registered gripper).

    Example: mgg grippers check franka shadow --no-hold
    """
    from mgg.grippers.registry import list_grippers
    from mgg.pipeline.check import check_gripper

    if names == ("all",):
        names = tuple(list_grippers())
    failed = []
    for n in names:
        rep = check_gripper(n, hold_test=not no_hold)
        click.echo(rep.format())
        if not rep.ok:
            failed.append(rep.gripper)
    if failed:
        click.echo(f"mgg: check failed for {', '.join(failed)}", err=True)
        sys.exit(1)


@grippers.command("show")
@click.argument("name")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="PNG file to write.")
@size_option("640x480", "Size of each view")
def show_cmd(name: str, out: Path, size: tuple[int, int]) -> None:
    """Render the open and the closed gripper with the palm frame's axes to a PNG.

    Example: mgg grippers show franka --out franka.png --size 640x480
    """
    from mgg.grippers.registry import get_gripper
    from mgg.report.gripper_render import render_gripper

    path = render_gripper(get_gripper(name), out, width=size[0], height=size[1])
    click.echo(f"wrote {path}")


@grippers.command("import")
@click.argument("model", type=click.Path(path_type=Path))
@click.option("--spec", "spec_path", required=True, type=click.Path(path_type=Path),
              help="spec.toml for the gripper (joints, palm frame, contacts).")
@click.option("--name", default=None, help="Gripper name (default: the spec's name).")
@click.option("--dest", default=None, type=click.Path(file_okay=False, path_type=Path),
              help="Grippers directory to write into (default: the first user grippers dir).")
@click.option("--force", is_flag=True, help="Replace an existing gripper folder of that name.")
def import_cmd(model: Path, spec_path: Path, name: str | None, dest: Path | None, force: bool) -> None:
    """Import a URDF or MJCF gripper MODEL: convex-decompose its meshes, write a gripper folder.

    Example: mgg grippers import robot.urdf --spec spec.toml --name mygripper
    """
    from mgg.grippers.importer import import_gripper

    folder = import_gripper(model, spec_path, name=name, dest=dest, force=force)
    click.echo(f"imported {folder.name} into {folder}")
    click.echo(f"check it with: mgg grippers check {folder}")
