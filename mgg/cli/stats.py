"""``mgg stats``: the paper's Table II (fall-time success per gripper) for a run."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("stats")
@click.argument("run_dir", type=click.Path(exists=True, path_type=Path))
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Where table2.csv / table2.md (and plots) go (default: RUN_DIR/stats).")
@click.option("--plot", is_flag=True,
              help="Also write fall-time and robustness histograms (PNG) per gripper.")
def stats_cmd(run_dir: Path, out: Path | None, plot: bool) -> None:
    """Print Table II for the label shards under RUN_DIR and write it as CSV and Markdown.

    Example: mgg stats runs/quick --plot
    """
    from mgg.report.stats import compute_stats, format_text, write_stats

    stats = compute_stats(run_dir)
    click.echo(format_text(stats), nl=False)
    _release_comparison(run_dir)
    dest = out if out is not None else (run_dir if run_dir.is_dir() else run_dir.parent) / "stats"
    paths = write_stats(stats, dest, plot=plot)
    click.echo("written: " + ", ".join(str(p) for p in paths.values()))


def _release_comparison(run_dir: Path) -> None:
    """Label shards re-labelled from an imported release (``release_fall_time`` kept beside
    mgg's own): the release's held share against mgg's, per gripper, and their agreement."""
    from mgg.interop.mgg_json import compare_release, format_release_comparison

    base = run_dir / "label" if (run_dir / "label").is_dir() else run_dir
    shards = [base] if base.is_file() else sorted(p for p in base.rglob("*.h5") if not p.name.startswith("."))
    rows = compare_release(shards)
    if not rows:
        return
    click.echo("\nthe imported release's labels against mgg's (fall time >= 3 s)")
    click.echo("\n".join(format_release_comparison(rows)))
