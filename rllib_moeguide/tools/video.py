"""Frames into a video: the episodes ``render`` recorded, side by side and labelled, written as GIF or MP4.

:func:`compose` lays each source's episodes out as one column (played one after another, each frame labelled with the
source and the episode's return; a column that ends early holds its last frame); :func:`write_video` writes the frames
(an MP4 needs imageio's ffmpeg plugin, else a GIF is written beside, with a note). Used by
:mod:`rllib_moeguide.tools.render`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Episode", "compose", "write_video"]


@dataclass
class Episode:
    frames: list
    ret: float | None
    length: int  # env steps of the episode (all of them, not only those shown)
    r_sim: float | None
    whole: bool = True  # ret and r_sim are the whole episode's (False: cut at the frames shown, no time limit)


def _labelled(frame: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    draw.rectangle([0, 0, image.width, 14], fill=(0, 0, 0))
    draw.text((4, 1), text, fill=(255, 255, 255))
    return np.asarray(image)


def compose(columns: list[tuple[str, list[Episode]]]) -> list[np.ndarray]:
    """Side-by-side frames of each source's episodes (played one after another), each column labelled; a column that
    ends early holds its last frame."""
    streams = []
    for label, eps in columns:
        frames = []
        for j, ep in enumerate(eps):
            text = f"{label} | ep {j + 1} return {ep.ret:.1f}" if ep.ret is not None else f"{label} | ep {j + 1}"
            frames += [_labelled(f, text) for f in ep.frames]
        streams.append(frames)
    total = max(len(s) for s in streams)
    return [np.concatenate([s[min(t, len(s) - 1)] for s in streams], axis=1) for t in range(total)]


def write_video(frames: list[np.ndarray], path: str, fps: int) -> str:
    """Write ``frames`` to ``path`` (.gif, or .mp4 with imageio's ffmpeg plugin); returns the path written."""
    import imageio.v2 as imageio

    if path.lower().endswith(".mp4"):
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            gif = path[:-4] + ".gif"
            print(
                "note: writing MP4 needs imageio's ffmpeg plugin (pip install imageio-ffmpeg); wrote a GIF "
                f"instead: {gif}"
            )
            path = gif
        else:
            imageio.mimsave(path, frames, fps=fps, macro_block_size=1)
            return path
    imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)
    return path
