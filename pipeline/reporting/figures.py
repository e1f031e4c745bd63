"""Saving matplotlib figures like every other output: atomically, never half-written."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from pipeline.io import atomic_path  # noqa: E402


def save_figure(fig, path: Path, *, tight: bool = True, dpi: int = 110, **savefig_kwargs) -> Path:
    """Save atomically (never a half-written PNG) and close the figure."""
    if tight:
        fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=Path(path).suffix.lstrip(".") or "png", **savefig_kwargs)
    finally:
        plt.close(fig)
    return Path(path)
