"""Animated GIF of an episode (offscreen rgb_array frames)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from pipeline.io import atomic_path


def save_gif(frames: list[np.ndarray], path: Path, fps: int = 20) -> Path:
    if not frames:
        raise ValueError("no frames to save")
    images = [Image.fromarray(f) for f in frames]
    with atomic_path(path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return path
