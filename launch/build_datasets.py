"""Build the contact-map and haptic-map datasets by synthesizing grasps in MuJoCo.

    python launch/build_datasets.py --objects=all --out=data

Writes OUT/grasps/<object>/chunk_*.npz (kept grasps, resumable: a rerun skips
finished chunks), OUT/contact_map/<object>.npz, OUT/haptic_map/<object>.npz,
OUT/stats.{json,md} (attempted, kept, distinct per object) and OUT/grasps.png.
"""

import time

import synergy_suite  # noqa: F401  first: picks MUJOCO_GL before dm_control loads
from absl import app, flags

from synergy_suite import cli
from synergy_suite.data import synthesis
from synergy_suite.tasks import objects

_OBJECTS = flags.DEFINE_string("objects", "all",
                               f"'all' or a comma list of {', '.join(objects.NAMES)}.")
_OUT = flags.DEFINE_string("out", "data", "Output directory.")
_TARGET = flags.DEFINE_integer("target_grasps", 300, "Kept grasps per object.")
_MAX_ATTEMPTS = flags.DEFINE_integer("max_attempts", 3000, "Attempt limit per object.")
_CHUNK = flags.DEFINE_integer("chunk_size", 25, "Attempts per chunk (one file).")
_WORKERS = flags.DEFINE_integer("workers", 2, "Worker processes (0: this process).")
_SEED = flags.DEFINE_integer("seed", 0, "Seed of the attempts and the sampling.")
_CONTACT = flags.DEFINE_integer("contact_clouds", 162, "Contact-map clouds per object.")
_HAPTIC = flags.DEFINE_integer("haptic_pairs", 2730, "Haptic-map pairs per object.")
_POINTS = flags.DEFINE_integer("num_points", 2048, "Points per contact cloud.")
_FIGURES = flags.DEFINE_bool("figures", True, "Render OUT/grasps.png (needs offscreen GL).")


def parse_objects(value: str):
    try:
        return objects.parse_names(value)
    except ValueError as e:
        raise app.UsageError(str(e)) from e


def main(argv):
    del argv
    try:
        config = synthesis.GenerationConfig(
            objects=parse_objects(_OBJECTS.value), target_grasps=_TARGET.value,
            max_attempts=_MAX_ATTEMPTS.value, chunk_size=_CHUNK.value, workers=_WORKERS.value,
            seed=_SEED.value, contact_clouds=_CONTACT.value, haptic_pairs=_HAPTIC.value,
            num_points=_POINTS.value)
    except ValueError as e:
        raise app.UsageError(str(e))
    start = time.time()
    stats = synthesis.generate(_OUT.value, config)
    synthesis.assemble_all(_OUT.value, config)
    wall = time.time() - start
    path = synthesis.write_stats(_OUT.value, list(stats.values()), wall)
    print(path.read_text())
    if _FIGURES.value:
        from synergy_suite.data import figures
        try:
            images, clouds = {}, {}
            for name in config.objects:
                grasp_set = synthesis.kept_grasps(_OUT.value, name, config)
                images[name] = figures.render_grasps(name, grasp_set["seeds"][:3])
                clouds[name] = (synthesis.object_mesh(name).vertices,
                                grasp_set["contact_maps"][0].astype(float))
            figures.grasp_sheet(f"{_OUT.value}/grasps.png", config.objects, images, clouds)
            print(f"wrote {_OUT.value}/grasps.png")
        except Exception as e:  # rendering needs EGL/OSMesa; the datasets are already written
            print(f"figures skipped: {type(e).__name__}: {e}")


if __name__ == "__main__":
    cli.run(main)
