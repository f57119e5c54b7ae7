"""Videos and frame strips that show the grasp: labelled frames, a PNG of key frames.

Each filmed episode's frames carry a banner (episode k of n, its outcome, the step
and the steps at the target so far), so a video says what happened without a log;
the strip beside it shows `columns` evenly spaced frames of every filmed episode,
one row each, for a page or an issue where a video does not play.
"""

import io
import os
from typing import List, Optional, Sequence

import numpy as np

from synergy_suite.fileio import atomic_output, atomic_write

_SUCCESS, _FAILURE = (30, 140, 60), (170, 40, 40)  # banner colours


def _font(size: int):
    from PIL import ImageFont
    return ImageFont.load_default(size=size)


def annotate(frames: Sequence[np.ndarray], episode: int, episodes: int, outcome: str,
             goal_steps: Sequence[int], needed: int,
             steps: Optional[Sequence[int]] = None) -> List[np.ndarray]:
    """Copies of one episode's frames with its banner: `steps[i]` is frame i's control
    step (default: i), `goal_steps[i]` how many steps before it had the object at the
    target, `needed` how many success takes."""
    from PIL import Image, ImageDraw
    steps = range(len(frames)) if steps is None else steps
    if len(goal_steps) != len(frames) or len(steps) != len(frames):
        raise ValueError(f"{len(frames)} frames but {len(goal_steps)} goal-step counts and "
                         f"{len(steps)} steps")
    success = outcome == "success"
    labelled = []
    for t, frame, at_target in zip(steps, frames, goal_steps):
        image = Image.fromarray(np.asarray(frame, np.uint8))
        size = max(10, image.height // 24)
        draw = ImageDraw.Draw(image)
        draw.rectangle((0, 0, image.width, int(size * 1.6)), fill=_SUCCESS if success
                       else _FAILURE)
        draw.text((6, size // 4), f"episode {episode + 1}/{episodes}: {outcome.replace('_', ' ')}"
                  f"   step {t}   at target {at_target}/{needed}", fill=(255, 255, 255),
                  font=_font(size))
        labelled.append(np.asarray(image))
    return labelled


def strip_path(video_path: str) -> str:
    """The PNG written beside a video: `clip.mp4` -> `clip.png`."""
    return os.path.splitext(video_path)[0] + ".png"


def write_strip(path: str, episodes: Sequence[Sequence[np.ndarray]], columns: int = 6,
                width: int = 320):
    """A PNG: one row per episode of `columns` evenly spaced frames, `width` px each."""
    from PIL import Image
    if not episodes or not all(len(e) for e in episodes):
        raise ValueError("a frame strip needs at least one frame per episode")
    rows = []
    for frames in episodes:
        picks = np.linspace(0, len(frames) - 1, columns).round().astype(int)
        tiles = []
        for i in picks:
            image = Image.fromarray(np.asarray(frames[i], np.uint8))
            height = round(image.height * width / image.width)
            tiles.append(np.asarray(image.resize((width, height), Image.LANCZOS)))
        rows.append(np.concatenate(tiles, axis=1))
    buffer = io.BytesIO()
    Image.fromarray(np.concatenate(rows, axis=0)).save(buffer, format="PNG", optimize=True)
    atomic_write(path, buffer.getvalue())


def write_video(path: str, frames, fps: int):
    """An mp4, written atomically: no half-written files."""
    import imageio.v2 as imageio

    if not frames:
        raise ValueError("no frames to write")
    with atomic_output(path) as tmp:
        with imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                macro_block_size=8) as writer:
            for frame in frames:
                writer.append_data(frame)
