"""Render the six paper objects on the table into one labelled PNG.

    python launch/render_objects.py --out=results/objects.png
"""

import synergy_suite  # noqa: F401  first: picks MUJOCO_GL before dm_control loads
import numpy as np
from absl import flags
from dm_control.mujoco import engine
from PIL import Image, ImageDraw

from synergy_suite import cli, fileio, tasks
from synergy_suite.tasks import objects

_OUT = flags.DEFINE_string("out", "results/objects.png", "Output PNG.")
_SIZE = flags.DEFINE_integer("size", 320, "Pixels per tile (square).", lower_bound=16)


def render_object(name, size):
    env = tasks.load(f"relocate_{name}", seed=0)
    env.reset()
    physics = env.physics
    camera = engine.MovableCamera(physics, height=size, width=size)
    position = env.task.prop.get_pose(physics)[0]
    extent = float(np.max(env.task.prop.extents))
    camera.set_pose(lookat=position, distance=0.12 + 1.6 * extent, azimuth=135,
                    elevation=-30)
    return camera.render()


def main(argv):
    del argv
    size = _SIZE.value
    grid = Image.new("RGB", (3 * size, 2 * size))
    for i, name in enumerate(objects.NAMES):
        tile = Image.fromarray(render_object(name, size))
        spec = objects.SPECS[name]
        ImageDraw.Draw(tile).text(
            (8, 8), f"{name}  x{spec.scale:g}  {spec.mass_kg:g} kg", fill=(0, 0, 0))
        grid.paste(tile, ((i % 3) * size, (i // 3) * size))
    with fileio.atomic_output(_OUT.value) as tmp:
        grid.save(tmp, format="PNG", optimize=True)
    print(f"wrote {_OUT.value}")


if __name__ == "__main__":
    cli.run(main)
