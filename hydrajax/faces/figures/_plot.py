"""The plotting back end of every figure: matplotlib on Agg (files only), PNG and PDF."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=True)

import matplotlib.pyplot as plt  # noqa: E402  (after the back end is chosen)


def pyplot():
    """``matplotlib.pyplot`` on the Agg back end."""
    return plt


def save(fig, plt, out_dir: Path, stem: str, tight: bool = True) -> list[Path]:
    """``stem.png`` and ``stem.pdf``; ``tight=False`` keeps a figure's own layout."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    if tight:
        fig.tight_layout()
    for ext in ("png", "pdf"):
        path = out_dir / f"{stem}.{ext}"
        fig.savefig(path, dpi=150, bbox_inches="tight")  # nothing clipped at the edge
        paths.append(path)
    plt.close(fig)
    return paths
