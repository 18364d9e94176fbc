"""The transfer matrix (the paper's Table III) from transfer shards.

Rows are source grippers, columns target grippers; a cell is the fraction of the source's
sampled successful grasps that also succeed on the target (fall time >= ``min_fall_time``).
The last column counts the distinct source grasps transferred from each row's gripper (the
paper's "#Source Grasps"); the last row counts the successful target grasps per column summed
over every source, the diagonal included (the paper's "#Success Target Grasps": e.g. Franka 706K
= 145K of its own + 561K new). Here the diagonal is measured (the source's grasps re-simulated
on itself), not 1 by construction.

Written as text (:func:`format_text`), CSV, Markdown and a heatmap PNG (matplotlib).
"""

from __future__ import annotations

import csv
import io
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mgg.grippers.registry import PAPER_ORDER, gripper_order  # noqa: F401 (re-exported)
from mgg.io.shards import read_shard
from mgg.report.png import write_png

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class TransferMatrix:
    """Counts behind Table III. ``tried`` and ``succeeded`` (S, T) int; ``source_grasps`` (S,)."""

    sources: list[str]
    targets: list[str]
    tried: np.ndarray
    succeeded: np.ndarray
    source_grasps: np.ndarray
    min_fall_time: float
    max_penetration: float | None = None

    @property
    def rates(self) -> np.ndarray:
        """(S, T) success rates; NaN where nothing was tried."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.tried > 0, self.succeeded / np.maximum(self.tried, 1), np.nan)

    @property
    def target_successes(self) -> np.ndarray:
        """(T,) successful target grasps over all sources, the diagonal included."""
        return self.succeeded.sum(axis=0)

    @property
    def new_target_successes(self) -> np.ndarray:
        """(T,) successful target grasps transferred from other grippers (diagonal excluded)."""
        out = self.succeeded.sum(axis=0).copy()
        for j, t in enumerate(self.targets):
            if t in self.sources:
                out[j] -= self.succeeded[self.sources.index(t), j]
        return out


def transfer_shards(transfer_dir: str | os.PathLike) -> list[Path]:
    """Every transfer shard under a run folder (``DIR/transfer/<target>/<object>.h5``) or under
    the ``transfer/`` folder itself."""
    p = Path(transfer_dir)
    root = p / "transfer" if (p / "transfer").is_dir() else p
    return sorted(s for s in root.glob("*/*.h5") if not s.name.startswith("."))


def compute_matrix(transfer_dir: str | os.PathLike, min_fall_time: float = 3.0,
                   max_penetration: float | None = None,
                   exclude: tuple[str, ...] = ()) -> TransferMatrix:
    """Count tried and successful transferred grasps per (source, target) over all shards.

    A grasp whose status is ``penetrating`` (it started inside the object) has fall time -1
    and so counts as a failure. max_penetration [m]: if given, a transferred grasp that
    started deeper than this counts as a failure whatever its fall time. exclude: statuses
    left out of the matrix altogether (e.g. ``("penetrating", "no_contact")``: the grasps the
    target could not start from, or that were out of its reach), so the rates are among the
    grasps the target could physically attempt.
    """
    tried: dict[tuple[str, str], int] = {}
    ok: dict[tuple[str, str], int] = {}
    source_keys: dict[str, set[tuple[str, int]]] = {}
    targets: set[str] = set()
    for path in transfer_shards(transfer_dir):
        d = read_shard(path, fields=["source_gripper", "source_index", "fall_time", "penetration",
                                     "status"])
        targets.add(d.gripper)
        src = np.asarray(d.grasps["source_gripper"], dtype=str)
        idx = np.asarray(d.grasps["source_index"], dtype=np.int64)
        good = np.asarray(d.grasps["fall_time"], float) >= min_fall_time - 1e-6
        if max_penetration is not None:
            good &= np.asarray(d.grasps["penetration"], float) <= max_penetration
        kept = ~np.isin(np.asarray(d.grasps["status"]).astype(str), list(exclude))
        for s in np.unique(src):
            m = (src == s) & kept
            key = (str(s), d.gripper)
            tried[key] = tried.get(key, 0) + int(m.sum())
            ok[key] = ok.get(key, 0) + int((m & good).sum())
            source_keys.setdefault(str(s), set()).update((d.object_id, int(i)) for i in idx[m])
    sources = gripper_order(source_keys)
    tgt = gripper_order(targets)
    t_arr = np.zeros((len(sources), len(tgt)), dtype=np.int64)
    s_arr = np.zeros_like(t_arr)
    for (s, t), n in tried.items():
        t_arr[sources.index(s), tgt.index(t)] = n
        s_arr[sources.index(s), tgt.index(t)] = ok[(s, t)]
    counts = np.array([len(source_keys[s]) for s in sources], dtype=np.int64)
    return TransferMatrix(sources, tgt, t_arr, s_arr, counts, float(min_fall_time), max_penetration)


def _rate_str(r: float) -> str:
    return "-" if not np.isfinite(r) else f"{r:.2f}"


def _table(m: TransferMatrix) -> list[list[str]]:
    """Header row, one row per source, a totals row (strings)."""
    rows = [["source \\ target", *m.targets, "source grasps"]]
    for i, s in enumerate(m.sources):
        rows.append([s, *(_rate_str(r) for r in m.rates[i]), str(int(m.source_grasps[i]))])
    rows.append(["successful target grasps", *(str(int(v)) for v in m.target_successes), ""])
    rows.append(["  of which new (other sources)", *(str(int(v)) for v in m.new_target_successes), ""])
    return rows


def format_text(m: TransferMatrix) -> str:
    """The matrix as aligned plain text, for the terminal."""
    rows = _table(m)
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    pen = "" if m.max_penetration is None else f", start penetration <= {m.max_penetration * 1e3:g} mm"
    lines = [f"Transfer success rates (fall time >= {m.min_fall_time:g} s{pen}), "
             "source rows x target columns"]
    for k, r in enumerate(rows):
        lines.append("  ".join(v.ljust(widths[0]) if c == 0 else v.rjust(widths[c])
                               for c, v in enumerate(r)))
        if k == 0 or k == len(m.sources):
            lines.append("-" * (sum(widths) + 2 * (len(widths) - 1)))
    return "\n".join(lines)


def to_markdown(m: TransferMatrix) -> str:
    """The matrix as a GitHub Markdown table."""
    rows = _table(m)
    out = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    for r in rows[1:]:
        out.append("| " + " | ".join(r) + " |")
    return "\n".join(out) + "\n"


def to_csv(m: TransferMatrix) -> str:
    """Long-form CSV: one line per (source, target) with counts and the rate, plus per-gripper
    totals as rows with an empty target (source grasps) or empty source (target successes)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["source", "target", "tried", "succeeded", "rate", "source_grasps", "target_successes"])
    rates = m.rates
    for i, s in enumerate(m.sources):
        for j, t in enumerate(m.targets):
            w.writerow([s, t, int(m.tried[i, j]), int(m.succeeded[i, j]),
                        "" if not np.isfinite(rates[i, j]) else f"{rates[i, j]:.6f}", "", ""])
    for i, s in enumerate(m.sources):
        w.writerow([s, "", "", "", "", int(m.source_grasps[i]), ""])
    for j, t in enumerate(m.targets):
        w.writerow(["", t, "", "", "", "", int(m.target_successes[j])])
    return buf.getvalue()


def render_heatmap(m: TransferMatrix) -> np.ndarray:
    """(H, W, 3) uint8 heatmap of the success rates (matplotlib, viridis, 0 to 1): each cell
    gives the rate and succeeded / tried; the source grasps per row and the successful target
    grasps per column are written beside the axes. Grey cells: nothing tried."""
    from mgg.report.png import figure, figure_image

    n_s, n_t = len(m.sources), len(m.targets)
    fig = figure(max(640, 110 * n_t + 330), max(420, 70 * n_s + 260))
    ax = fig.add_subplot()
    rates = np.ma.masked_invalid(m.rates)
    cmap = _viridis()
    im = ax.imshow(rates, cmap=cmap, vmin=0.0, vmax=1.0, aspect="auto")
    for i in range(n_s):
        for j in range(n_t):
            r = m.rates[i, j]
            txt = "-" if not np.isfinite(r) else f"{r:.2f}\n{int(m.succeeded[i, j])}/{int(m.tried[i, j])}"
            dark = np.isfinite(r) and r < 0.6
            ax.text(j, i, txt, ha="center", va="center", fontsize=9,
                    color="white" if dark else "black")
    ax.set_xticks(range(n_t), [f"{t}\n{int(s)} ok" for t, s in zip(m.targets, m.target_successes,
                                                                   strict=True)])
    ax.set_yticks(range(n_s), [f"{s} ({int(g)} grasps)" for s, g in zip(m.sources, m.source_grasps,
                                                                        strict=True)])
    ax.set_xlabel("target gripper (successful target grasps over every source)")
    ax.set_ylabel("source gripper (source grasps transferred)")
    what = f"fall time >= {m.min_fall_time:g} s"
    if m.max_penetration is not None:
        what += f", start penetration <= {m.max_penetration * 1000:g} mm"
    ax.set_title(f"Transfer success rate ({what})")
    bar = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    bar.set_label("success rate (succeeded / tried)")
    fig.tight_layout()
    return figure_image(fig)


def _viridis():
    import matplotlib

    return matplotlib.colormaps["viridis"].with_extremes(bad="#d0d0d0")


def write_matrix(m: TransferMatrix, out_dir: str | os.PathLike, stem: str = "transfer_matrix") -> dict[str, Path]:
    """Write ``<stem>.csv``, ``<stem>.md`` and ``<stem>.png`` into ``out_dir``; their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"csv": out / f"{stem}.csv", "md": out / f"{stem}.md", "png": out / f"{stem}.png"}
    for kind, text in (("csv", to_csv(m)), ("md", to_markdown(m))):
        tmp = paths[kind].with_name(f".{paths[kind].name}.{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, paths[kind])
    write_png(paths["png"], render_heatmap(m))
    log.debug("transfer matrix written to %s.{csv,md,png}", out / stem)
    return paths
