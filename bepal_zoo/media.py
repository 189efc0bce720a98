"""Recordings of played episodes: animated GIFs (Pillow) and mp4 videos (imageio's ffmpeg writer), both from
the ``video`` extra (Pillow also comes with ``plots``)."""

from __future__ import annotations

import numpy as np

from bepal_zoo.common.extras import require


def check_video() -> None:
    """Fail before playing when ``--video`` cannot be written: one line naming the extra."""
    for module in ("imageio.v2", "imageio_ffmpeg"):
        require(module, "video", "--video")  # (--gif needs Pillow alone)


def write_gif(frames: list[np.ndarray], path: str, fps: float = 5.0) -> None:
    """Animated GIF of ``(H, W, 3)`` uint8 frames, looping (Pillow merges identical consecutive frames)."""
    image = require("PIL.Image", "video", "--gif")
    images = [image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)


def write_video(frames: list[np.ndarray], path: str, fps: float = 5.0) -> None:
    """mp4 of ``(H, W, 3)`` uint8 frames with imageio's ffmpeg writer."""
    check_video()
    imageio = require("imageio.v2", "video", "--video")
    imageio.mimwrite(path, frames, fps=fps)
