"""``mgg objects``: list an object set, prepare it (cached), picture one object."""

from __future__ import annotations

import sys
import time

import click

from mgg.cli.options import config_option, size_option

_SET_HELP = "'builtin' (default) or a folder of meshes (plain, Google Scanned Objects or YCB layout)."


def _objects_cfg(config: str | None, scale: float | None):
    from mgg.config import load_config, override

    cfg = load_config(config)
    if scale is not None:
        cfg = override(cfg, objects__scale=scale)
    return cfg


_format_opt = click.option("--format", "fmt", type=click.Choice(["auto", "builtin", "folder", "gso", "ycb"]),
                           default="auto", show_default=True, help="Layout of the set folder.")
_scale_opt = click.option("--scale", type=float, default=None,
                          help="Multiply every mesh of the set (e.g. 0.001 for millimetres); "
                               "default: objects.scale of the config.")
_config_opt = config_option()


@click.group("objects")
def objects() -> None:
    """Object sets: list, prepare (repair, mass, convex parts, distance field), show.

    Example: mgg objects list
    """


@objects.command("list")
@click.argument("set_spec", required=False, default="builtin", metavar="[SET]")
@_format_opt
@_scale_opt
def list_cmd(set_spec: str, fmt: str, scale: float | None) -> None:
    """List the objects of SET (the built-in set by default).

    Example: mgg objects list ~/data/ycb --format ycb
    """
    from mgg.objects.loaders import list_objects

    sources = list_objects(set_spec, fmt, 1.0 if scale is None else scale)
    click.echo(f"{'id':24s} {'category':10s} {'name':28s} file")
    for s in sources:
        click.echo(f"{s.id:24s} {s.category:10s} {s.name:28s} {s.path}")
    click.echo(f"{len(sources)} objects in {set_spec}")


@objects.command("prepare")
@click.argument("set_spec", default="builtin", metavar="SET")
@click.option("--ids", default="", help="Only these ids (comma-separated).")
@_format_opt
@_scale_opt
@_config_opt
@click.option("--no-cache", is_flag=True, help="Prepare again even if cached (and do not write the cache).")
def prepare_cmd(set_spec: str, ids: str, fmt: str, scale: float | None, config: str | None,
                no_cache: bool) -> None:
    """Prepare every object of SET: repair, mass, CoACD parts, distance field (cached on disk).

    Objects that cannot be prepared are reported and skipped; the exit status is 1 if any was.

    Example: mgg objects prepare builtin --ids mug,banana
    """
    from mgg.objects.loaders import list_objects, select_objects
    from mgg.objects.prepare import prepare_set
    from mgg.paths import cache_dir

    cfg = _objects_cfg(config, scale)
    sources = list_objects(set_spec, fmt, cfg.objects.scale)
    if ids:
        sources = select_objects(sources, [i.strip() for i in ids.split(",") if i.strip()], set_spec)
    click.echo(f"preparing {len(sources)} objects (cache: {cache_dir(cfg.objects.cache_dir)})")
    t0 = time.perf_counter()
    last = [t0]

    def progress(src, obj, err) -> None:
        now = time.perf_counter()
        dt, last[0] = now - last[0], now
        if obj is None:
            click.echo(f"  FAILED {err}")
            return
        flags = "" if obj.mass_source == "mesh" else f"  [mass from {obj.mass_source}]"
        rep = f"  repaired: {'; '.join(obj.repairs)}" if obj.repairs else ""
        click.echo(f"  {obj.id:24s} {len(obj.parts):3d} parts  {obj.mass * 1000:8.1f} g  "
                   f"{obj.extents.max() * 100:5.1f} cm  {dt:6.2f} s{flags}{rep}")

    done, failed = prepare_set(sources, cfg.objects, progress=progress, use_cache=not no_cache)
    click.echo(f"{len(done)} prepared, {len(failed)} failed, {time.perf_counter() - t0:.1f} s")
    for _oid, err in failed:
        click.echo(f"failed: {err}", err=True)
    if failed:
        sys.exit(1)


@objects.command("show")
@click.argument("object_id", metavar="ID")
@click.option("--set", "set_spec", default="builtin", show_default=True, help=_SET_HELP)
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="PNG file to write.")
@size_option("960x480")
@_format_opt
@_scale_opt
@_config_opt
def show_cmd(object_id: str, set_spec: str, out: str, size: tuple[int, int], fmt: str,
             scale: float | None, config: str | None) -> None:
    """Write a picture of object ID: its mesh beside its convex parts.

    Example: mgg objects show mug --out mug.png --size 960x480
    """
    from mgg.objects.loaders import find_object
    from mgg.objects.prepare import prepare_object
    from mgg.objects.show import render_object
    from mgg.report.png import write_png

    w, h = size
    cfg = _objects_cfg(config, scale)
    obj = prepare_object(find_object(object_id, set_spec, fmt, cfg.objects.scale), cfg.objects)
    path = write_png(out, render_object(obj, width=w, height=h))
    click.echo(f"{obj.id}: {len(obj.parts)} parts, {obj.mass * 1000:.1f} g, "
               f"{obj.volume * 1e6:.1f} cm^3 -> {path}")
