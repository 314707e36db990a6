"""Figures of a run and of an experiment, drawn headless (matplotlib's Agg canvas, no pyplot).

``plot_run``: best and mean fitness per generation of one run, like the thesis's figures
4-2 to 4-6. ``plot_experiment``: best-so-far per generation, one line per model (the median
over seeds) with a band from the lowest to the highest seed. Both write the PNG atomically.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from gaitbot.files import write_bytes_atomic


def _figure(width_in: float = 7.0, height_in: float = 4.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _generation_axis(ax) -> None:
    """x: generations 1, 2, … (history.csv counts from 0; figures count as people do), whole ticks only."""
    from matplotlib.ticker import MaxNLocator

    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlim(left=1)


def _save(fig, path: str | os.PathLike) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return write_bytes_atomic(path, buf.getvalue())


def plot_run(rows: Sequence[Mapping[str, float]], path: str | os.PathLike, *, title: str = "",
             ylabel: str = "fitness (distance, m)") -> Path:
    """Draw best, mean and best-so-far per generation from history rows; returns the path."""
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    g = np.array([r["generation"] for r in rows], dtype=float) + 1
    if rows:
        ax.plot(g, [r["best"] for r in rows], lw=1.2, color="C0", label="best of generation")
        ax.plot(g, [r["mean"] for r in rows], lw=0.9, color="C1", alpha=0.8, label="mean of generation")
        if any(r["best_so_far"] != r["best"] for r in rows):  # equal when re-evaluation is deterministic
            ax.plot(g, [r["best_so_far"] for r in rows], lw=0.8, ls="--", color="0.4", label="best so far")
        ax.legend(loc="upper left", fontsize=8, frameon=False)
    _generation_axis(ax)
    ax.set_ylabel(ylabel)
    ax.set_title(title or "gaitbot evolve", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_experiment(curves: Mapping[str, np.ndarray], path: str | os.PathLike, *, title: str = "",
                    ylabel: str = "best distance so far (m)") -> Path:
    """One line per model: ``curves[model]`` has shape (n_seeds, n_generations).

    Draws the median over seeds and a band from the lowest to the highest seed.
    """
    fig = _figure(7.5, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    for k, (model, arr) in enumerate(curves.items()):
        arr = np.asarray(arr, dtype=float)
        if arr.ndim != 2 or arr.shape[1] == 0:
            continue
        g = np.arange(arr.shape[1]) + 1
        color = f"C{k}"
        ax.plot(g, np.median(arr, axis=0), color=color, lw=1.5,
                label=f"{model}: median of {arr.shape[0]} seed{'s' if arr.shape[0] != 1 else ''}"
                      + (", band lowest–highest" if arr.shape[0] > 1 else ""))
        if arr.shape[0] > 1:
            ax.fill_between(g, arr.min(axis=0), arr.max(axis=0), color=color, alpha=0.18, lw=0)
    _generation_axis(ax)
    ax.set_ylabel(ylabel)
    ax.set_title(title or "thesis experiment", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8, frameon=False)
    fig.tight_layout()
    return _save(fig, path)


def plot_transfer(result: Mapping, path: str | os.PathLike, *, title: str = "") -> Path:
    """Draw a transfer figure (``twin.transfer.TransferResult.to_dict()``): distance kept per
    factor at both ends of its range, and the distribution over the joint samples."""
    fig = _figure(9.0, 4.0)
    ax, hist = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    factors = result["factors"]
    y = np.arange(len(factors))
    low = [f["kept_low"] for f in factors]
    high = [np.nan if f["kept_high"] is None else f["kept_high"] for f in factors]
    ax.barh(y - 0.2, low, height=0.4, color="#4477aa", label="low end")
    ax.barh(y + 0.2, high, height=0.4, color="#ee7733", label="high end")
    ax.set_yticks(y, [f"{f['name']} ({f['low']:g}" + ("" if f["high"] is None else f"…{f['high']:g}") + ")"
                      for f in factors], fontsize=8)
    ax.invert_yaxis()
    ax.axvline(1.0, color="0.3", lw=0.8)
    ax.axvline(0.8, color="0.3", lw=0.8, ls=":")
    ax.set_xlabel("distance kept (perturbed ÷ nominal)")
    ax.set_title("one factor at a time", fontsize=9)
    ax.set_xlim(0.0, max(1.35, np.nanmax([*low, *high]) + 0.1))
    ax.legend(fontsize=7, loc="lower right")
    kept = [s["kept"] for s in result["samples"]]
    hist.hist(kept, bins=min(30, max(5, len(kept) // 3)), color="#4477aa")
    hist.axvline(0.8, color="0.3", lw=0.8, ls=":")
    hist.set_title(f"{len(kept)} joint samples: median {np.median(kept):.2f}, "
                   f"p10 {np.percentile(kept, 10):.2f}", fontsize=9)
    hist.set_xlabel("distance kept")
    hist.set_ylabel("samples")
    s = result["summary"]
    fig.suptitle(f"{title or result['suite']}: nominal {result['nominal_m']:.2f} m; all conditions: "
                 f"median kept {s['median_kept']:.2f}, p10 {s['p10_kept']:.2f}", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
