"""The paper's Table II for a run: fall-time success rates per gripper, from label shards.

Columns (percent of a gripper's grasps): ``>3s`` held the whole test (fall time >= 3 s),
``>2s`` / ``>1s`` fall time of at least 2 s / 1 s, ``>0s`` made contact (fall time >= 0),
``failure`` no contact, partial contact, penetrating or unstable (fall time < 0); the
share that started penetrating; the held grasps' robustness (the disturbance test's smallest
held force) quantiles, the share at the test's cap and the largest share tied at one value;
then the number of grasps. With the paper's 3 s test, ``>0s + failure = 100``. Written as
text, CSV and Markdown; ``--plot`` adds fall-time and robustness histograms per gripper (PNG,
drawn with matplotlib).
"""

from __future__ import annotations

import dataclasses
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mgg.errors import CorruptShard, ShardError
from mgg.grippers.registry import gripper_order
from mgg.report.png import write_png

log = logging.getLogger(__name__)

THRESHOLDS = (3.0, 2.0, 1.0, 0.0)  # [s] the paper's columns
#: what the columns count, printed under the table (the paper's "> 3 s" is "at least 3 s":
#: a held grasp's fall time is the test time, 3 s)
LEGEND = (">Ts %: fall time of at least T s (>3s: held the whole 3 s test); failure %: fall "
          "time -1 (no or partial contact, penetrating, unstable)")
COLUMNS = ("gripper", "fingers", ">3s %", ">2s %", ">1s %", ">0s %", "failure %", "unstable",
           "penetrating %", "robust p10/p50/p90 N", "at cap %", "max tie %", "grasps", "pairs")


@dataclass(frozen=True)
class GripperStats:
    """One row of Table II, with the fall times behind it (for histograms)."""

    gripper: str
    fingers: int
    fall_times: np.ndarray  # (N,) [s]
    unstable: int
    pairs: int
    penetrating: int = 0  # grasps that started inside the object (failures, not simulated)
    robustness: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))  # held grasps' [N]
    cap: float = float("nan")  # [N] the disturbance test's cap (nan: not run)

    def robustness_quantiles(self) -> str:
        """'p10/p50/p90' of the held grasps' robustness [N], '-' without a disturbance test."""
        r = self.robustness
        if r.size == 0 or not np.isfinite(self.cap):
            return "-"
        return "/".join(f"{q:.1f}" for q in np.quantile(r, (0.1, 0.5, 0.9)))

    def max_tie(self) -> float:
        """Percent of the held grasps that share one robustness value (within 1 %): how far
        the ranking of held grasps is a tie (100: all equal, the fall-off test alone)."""
        return tie_share(self.robustness) if np.isfinite(self.cap) else float("nan")

    def at_cap(self) -> float:
        """Percent of the held grasps whose robustness reached the cap (the test could not tell)."""
        r = self.robustness
        if r.size == 0 or not np.isfinite(self.cap):
            return float("nan")
        return 100.0 * float(np.mean(r >= self.cap * (1 - 1e-6)))

    @property
    def n(self) -> int:
        return int(self.fall_times.size)

    def percent(self, column: str) -> float:
        """Percent of grasps in a column: ">3s", ">2s", ">1s", ">0s" or "failure"."""
        f = self.fall_times
        if f.size == 0:
            return float("nan")
        # ">Ts" counts fall times of at least T: a grasp that held a shorter test (test_time
        # 1 s, say) has fall time == test time and must count in that column.
        eps = 1e-9
        sel = {">3s": f >= 3.0 - eps, ">2s": f >= 2.0 - eps, ">1s": f >= 1.0 - eps, ">0s": f >= 0.0,
               "failure": f < 0.0}[column]
        return 100.0 * float(np.mean(sel))

    def row(self) -> list[str]:
        pct = [f"{self.percent(c):.2f}" for c in (">3s", ">2s", ">1s", ">0s", "failure")]
        pen = 100.0 * self.penetrating / self.n if self.n else float("nan")
        return [self.gripper, str(self.fingers), *pct, str(self.unstable), f"{pen:.2f}",
                self.robustness_quantiles(), f"{self.at_cap():.1f}", f"{self.max_tie():.1f}",
                str(self.n), str(self.pairs)]


def tie_share(values: np.ndarray, rel: float = 0.01) -> float:
    """Percent of ``values`` within ``rel`` (relative, and 1e-9 absolute) of the single value
    that has the most of them; nan for none."""
    v = np.sort(np.asarray(values, dtype=float))
    if v.size == 0:
        return float("nan")
    hi = np.searchsorted(v, v * (1 + rel) + 1e-9, side="right")
    return 100.0 * float(np.max(hi - np.arange(v.size))) / v.size


def label_shards(label_dir: str | os.PathLike) -> list[Path]:
    """Label shards under a run folder (``DIR/label``) or a label folder, sorted."""
    root = Path(label_dir)
    if root.is_file():
        return [root]
    base = root / "label" if (root / "label").is_dir() else root
    return sorted(p for p in base.rglob("*.h5") if not p.name.startswith("."))


def compute_stats(label_dir: str | os.PathLike) -> list[GripperStats]:
    """One :class:`GripperStats` per gripper found under ``label_dir``, in the paper's order."""
    from mgg.io.shards import read_shard

    falls: dict[str, list[np.ndarray]] = {}
    robust: dict[str, list[np.ndarray]] = {}
    unstable: dict[str, int] = {}
    penetrating: dict[str, int] = {}
    caps: dict[str, float] = {}
    pairs: dict[str, int] = {}
    fingers: dict[str, int] = {}
    for p in label_shards(label_dir):
        try:
            s = read_shard(p, fields=["fall_time", "status", "robustness"])
        except CorruptShard:
            raise  # a table without it would look complete
        except ShardError as e:
            log.warning("skipping %s: %s", p, e)
            continue
        if s.stage != "label":
            continue
        g = s.gripper
        status = np.asarray(s.grasps["status"]).astype(str)
        falls.setdefault(g, []).append(np.asarray(s.grasps["fall_time"], dtype=float))
        unstable[g] = unstable.get(g, 0) + int(np.sum(status == "unstable"))
        penetrating[g] = penetrating.get(g, 0) + int(np.sum(status == "penetrating"))
        if "robustness" in s.grasps and int(s.attrs.get("disturbance_enabled", 0)):
            robust.setdefault(g, []).append(np.asarray(s.grasps["robustness"], float)[status == "held"])
            caps[g] = float(s.attrs.get("disturbance_cap", float("nan")))
        pairs[g] = pairs.get(g, 0) + 1
        fingers.setdefault(g, int(s.gripper_info.get("fingers", 0) or 0))
    if not falls:
        raise ShardError(f"no label shards under {label_dir}; run `mgg label` first")
    return [GripperStats(g, fingers[g], np.concatenate(falls[g]), unstable[g], pairs[g],
                         penetrating[g], np.concatenate(robust[g]) if g in robust else np.zeros(0),
                         caps.get(g, float("nan")))
            for g in gripper_order(falls)]


def _rows(stats: list[GripperStats]) -> list[list[str]]:
    return [list(COLUMNS)] + [s.row() for s in stats]


def format_text(stats: list[GripperStats]) -> str:
    """Table II as aligned plain text."""
    rows = _rows(stats)
    w = [max(len(r[i]) for r in rows) for i in range(len(COLUMNS))]
    lines = ["  ".join(c.ljust(w[i]) if i == 0 else c.rjust(w[i]) for i, c in enumerate(r))
             for r in rows]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join([*lines, LEGEND]) + "\n"


def to_markdown(stats: list[GripperStats]) -> str:
    """Table II as a Markdown table."""
    rows = _rows(stats)
    out = ["| " + " | ".join(rows[0]) + " |", "|" + "|".join(["---"] + ["---:"] * (len(COLUMNS) - 1)) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows[1:]]
    return "\n".join([*out, "", LEGEND]) + "\n"


def to_csv(stats: list[GripperStats]) -> str:
    """Table II as CSV (percent columns unrounded to 2 decimals as in the text)."""
    return "\n".join(",".join(r) for r in _rows(stats)) + "\n"


#: [s] width of the fall-time histogram's bins below the test time
FALL_BIN = 0.25


def _bar_labels(ax, bars, counts) -> None:
    for b, c in zip(bars, counts, strict=True):
        if c:
            ax.annotate(f"{int(c)}", (b.get_x() + b.get_width() / 2, b.get_height()),
                        ha="center", va="bottom", fontsize=8, xytext=(0, 1),
                        textcoords="offset points")


def _tidy(ax) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.spines[["top", "right"]].set_visible(False)
    ax.margins(y=0.12)


def render_histogram(s: GripperStats, size: tuple[int, int] = (960, 600)) -> np.ndarray:
    """(H, W, 3) uint8 fall-time histogram of one gripper (matplotlib): the failures (fall
    time -1: no contact, partial contact, penetrating, unstable) as their own bar, the grasps
    that fell in bins of :data:`FALL_BIN` seconds, and those held the whole test (fall time =
    test time) as their own bar, each bar labelled with its count."""
    from mgg.report.png import figure, figure_image

    f = np.asarray(s.fall_times, dtype=float)
    test = max(3.0, float(f.max()) if f.size else 3.0)
    held = f >= test - 1e-9
    edges = np.arange(0.0, test + 1e-9, FALL_BIN)
    fell = np.histogram(f[(f >= 0) & ~held], bins=edges)[0]
    counts = np.concatenate([[int(np.sum(f < 0))], fell, [int(held.sum())]])
    labels = ["failed\n(-1)"] + [f"{a:g}-{b:g}" for a, b in zip(edges[:-1], edges[1:], strict=True)] \
        + [f"held\n{test:g} s"]
    colours = ["#c0392b"] + ["#2e6db4"] * len(fell) + ["#27ae60"]
    fig = figure(*size)
    ax = fig.add_subplot()
    x = np.arange(len(counts))
    _bar_labels(ax, ax.bar(x, counts, color=colours, width=0.85), counts)
    ax.set_xticks(x, labels, fontsize=7, rotation=0)
    ax.set_xlabel(f"fall-off time [s] (bins of {FALL_BIN:g} s; failed: never touched, "
                  "partial contact, penetrating or unstable)")
    ax.set_ylabel("grasps")
    ax.set_title(f"{s.gripper}: {s.n} grasps, {s.percent('>3s'):.1f} % held the whole "
                 f"{test:g} s test, {s.percent('failure'):.1f} % failed")
    _tidy(ax)
    fig.tight_layout()
    return figure_image(fig)


def render_robustness(s: GripperStats, bins: int = 20, size: tuple[int, int] = (960, 600)) -> np.ndarray:
    """(H, W, 3) uint8 robustness histogram of one gripper's held grasps (matplotlib): the
    smallest force held over the six directions, in ``bins`` bins from 0 to the cap; grasps
    that reached the cap (the test could not tell them apart) are their own bar."""
    from mgg.report.png import figure, figure_image

    r, cap = np.asarray(s.robustness, dtype=float), float(s.cap)
    at_cap = r >= cap * (1 - 1e-6)
    edges = np.linspace(0.0, cap, bins + 1)
    counts = np.concatenate([np.histogram(r[~at_cap], bins=edges)[0], [int(at_cap.sum())]])
    fig = figure(*size)
    ax = fig.add_subplot()
    width = edges[1] - edges[0]
    centres = np.concatenate([edges[:-1] + width / 2, [cap + width]])
    colours = ["#2e8b57"] * bins + ["#d68910"]
    _bar_labels(ax, ax.bar(centres, counts, width=0.9 * width, color=colours), counts)
    ticks = np.linspace(0.0, cap, min(bins, 10) + 1)[:-1]
    ax.set_xticks([*ticks, cap + width], [f"{v:g}" for v in ticks] + [f"at cap\n{cap:g}"],
                  fontsize=8)
    ax.set_xlabel("robustness [N]: smallest force held along the palm's \u00b1x, \u00b1y, "
                  f"\u00b1z (bins of {width:g} N)")
    ax.set_ylabel("held grasps")
    ax.set_title(f"{s.gripper}: {r.size} held grasps, robustness p10/p50/p90 "
                 f"{s.robustness_quantiles()} N, {s.at_cap():.0f} % at the {cap:g} N cap")
    _tidy(ax)
    fig.tight_layout()
    return figure_image(fig)


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_stats(stats: list[GripperStats], out_dir: str | os.PathLike, stem: str = "table2",
                plot: bool = False) -> dict[str, Path]:
    """Write ``<stem>.csv`` and ``<stem>.md`` (and with ``plot`` one
    ``fall_time_<gripper>.png`` per gripper) into ``out_dir``; {kind: path}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"csv": out / f"{stem}.csv", "md": out / f"{stem}.md"}
    _write_text(paths["csv"], to_csv(stats))
    _write_text(paths["md"], to_markdown(stats))
    if plot:
        for s in stats:
            paths[f"png_{s.gripper}"] = write_png(out / f"fall_time_{s.gripper}.png",
                                                  render_histogram(s))
            if s.robustness.size and np.isfinite(s.cap):
                paths[f"robustness_{s.gripper}"] = write_png(out / f"robustness_{s.gripper}.png",
                                                             render_robustness(s))
    log.debug("Table II written to %s.{csv,md}", out / stem)
    return paths
