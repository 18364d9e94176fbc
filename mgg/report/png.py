"""Reading and writing report pictures (PNG), and turning a matplotlib figure into one.

Pictures are (H, W, 3) uint8 RGB arrays. Files are written under a temporary name and renamed
into place, so a picture under its name is always whole.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np


def write_png(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Write an (H, W, 3) uint8 image as a PNG (atomically); the path."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    Image.fromarray(np.ascontiguousarray(img, dtype=np.uint8)[..., :3]).save(tmp, format="PNG")
    os.replace(tmp, path)
    return path


def read_png(path: str | os.PathLike) -> np.ndarray:
    """An (H, W, 3) uint8 RGB array of a PNG file."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB")).copy()


def figure(width_px: int, height_px: int, dpi: int = 100) -> Any:
    """A matplotlib figure of exactly ``width_px`` x ``height_px`` pixels (no pyplot, no GUI
    backend: safe in worker processes and threads)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def figure_image(fig: Any) -> np.ndarray:
    """The (H, W, 3) uint8 pixels of a figure drawn at its own size."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def save_figure(fig: Any, path: str | os.PathLike) -> Path:
    """Write a figure as a PNG at its own size (atomically); the path."""
    return write_png(path, figure_image(fig))


def caption(img: np.ndarray, texts: list[tuple[float, float, str, str]],
            fontsize: float | None = None) -> np.ndarray:
    """``img`` (H, W, 3) with text drawn on it by matplotlib, same size: each of ``texts`` is
    (x, y) in pixels from the top left, the text, and its anchor ("top" or "bottom"), set in
    white on a dark translucent box so it reads on any background."""
    h, w = img.shape[:2]
    fig = figure(w, h)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.imshow(img, interpolation="none", extent=(0, w, h, 0))
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_axis_off()
    size = fontsize or max(5.0, min(13.0, h / 40))
    for x, y, text, anchor in texts:
        ax.text(x, y, text, va=anchor, ha="left", fontsize=size, color="white",
                bbox={"facecolor": "black", "alpha": 0.6, "edgecolor": "none", "pad": 2.5})
    return figure_image(fig)
