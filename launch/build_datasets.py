"""Build the contact-map and haptic-map datasets by synthesizing grasps in MuJoCo.

    python launch/build_datasets.py --objects=all --out=data
    python launch/build_datasets.py --mesh=mug.stl --scale=0.001 --out=data

Writes OUT/grasps/<object>/set_back.json (the set-back band its pilot chose),
OUT/grasps/<object>/chunk_*.npz (kept grasps, resumable: a rerun skips
finished chunks), OUT/contact_map/<object>.npz, OUT/haptic_map/<object>.npz,
OUT/stats.{json,md} (attempted, kept, distinct per object) and OUT/grasps.png.
--pilot_only stops after the set-back pilot; --outcomes=N instead tells how each
object's first N attempts end (the stage that lost them), writing no chunk.
"""

import pathlib
import sys
import time

import synergy_suite  # noqa: F401  first: picks MUJOCO_GL before dm_control loads
from absl import app, flags

from synergy_suite import cli
from synergy_suite.data import set_back, synthesis
from synergy_suite import tasks
from synergy_suite.tasks import mesh_object, objects

_OBJECTS = flags.DEFINE_string("objects", "all",
                               f"'all' or a comma list of {', '.join(objects.NAMES)}.")
_MESH_OBJECT = cli.define_mesh_flags()
_OUT = flags.DEFINE_string("out", "data", "Output directory.")
_TARGET = flags.DEFINE_integer("target_grasps", 300, "Kept grasps per object.",
                              lower_bound=2)
_MAX_ATTEMPTS = flags.DEFINE_integer("max_attempts", 3000, "Attempt limit per object.",
                                    lower_bound=1)
_CHUNK = flags.DEFINE_integer("chunk_size", 25, "Attempts per chunk (one file).",
                             lower_bound=1)
_WORKERS = flags.DEFINE_integer("workers", 2, "Worker processes (0: this process).",
                               lower_bound=0)
_SEED = flags.DEFINE_integer("seed", 0, "Seed of the attempts and the sampling.")
_CONTACT = flags.DEFINE_integer("contact_clouds", 162, "Contact-map clouds per object.",
                               lower_bound=synthesis.MIN_CLOUDS)
_HAPTIC = flags.DEFINE_integer("haptic_pairs", 2730, "Haptic-map pairs per object.",
                              lower_bound=synthesis.MIN_CLOUDS)
_POINTS = flags.DEFINE_integer("num_points", 2048, "Points per contact cloud.",
                              lower_bound=synthesis.MIN_POINTS)
_PILOT = flags.DEFINE_integer("pilot_attempts", 30, "Attempts per candidate set-back band "
                              "in each object's pilot (data/set_back.py).")
_PILOT_ONLY = flags.DEFINE_bool("pilot_only", False, "Only choose each object's set-back "
                                "band (OUT/grasps/<object>/set_back.json) and print the "
                                "pilot's table; --out_table also writes it.")
_OUTCOMES = flags.DEFINE_integer("outcomes", 0, "If > 0: no datasets; each object's pilot "
                                 "(if not run yet), then this many of its first grasp "
                                 "attempts (the chunks' own), and a table of how they "
                                 "ended: placement, closing, lift, shake or kept.",
                                 lower_bound=0)
_OUT_TABLE = flags.DEFINE_string("out_table", "", "With --pilot_only or --outcomes: a "
                                 "Markdown file for the table, the command and the versions.")
_FIGURES = flags.DEFINE_bool("figures", True, "Render OUT/grasps.png (needs offscreen GL).")


def parse_objects(value: str):
    try:
        return objects.parse_names(value)
    except ValueError as e:
        raise app.UsageError(str(e)) from e


def chosen_objects():
    """--objects, and the --mesh object: with --mesh alone, that object only."""
    try:
        mesh = _MESH_OBJECT()
        if mesh is not None:
            print(mesh_object.rest_report(mesh), file=sys.stderr)
    except (ValueError, tasks.MeshError) as e:
        raise app.UsageError(str(e)) from e
    if mesh is None:
        return parse_objects(_OBJECTS.value)
    built_in = parse_objects(_OBJECTS.value) if flags.FLAGS["objects"].present else ()
    return tuple(built_in) + (mesh,)


_PILOT_TEXT = ("Grasps kept (held through lift and shake) of the pilot's attempts in each "
               "candidate set-back band (cm behind the object's centre, towards the arm), "
               "and the band chosen: the most kept, ties to the earlier.")
_OUTCOMES_TEXT = ("How each object's first grasp attempts ended (the attempts its grasp data "
                  "make, in the band its pilot chose), by the first stage that failed: no "
                  "placement of the hand clear of the object, no finger on the object while "
                  "closing, under two hand-object contacts after the squeeze, the object not "
                  "8 cm up after the lift, or the object more than 6 cm from the palm after "
                  "the shake.")


def _write_report(path, title: str, text: str, table: str, wall: float) -> None:
    from synergy_suite import fileio, versions
    report = (f"# {title} (generated by launch/build_datasets.py)\n\n"
              f"Command: `python launch/build_datasets.py {' '.join(sys.argv[1:])}`  \n"
              f"Versions: {versions.describe()}; wall {wall:.0f} s on {_WORKERS.value} "
              f"worker processes.\n\n{text}\n\n" + table)
    fileio.atomic_write(pathlib.Path(path), report.encode())


def main(argv):
    del argv
    if _PILOT_ONLY.value and _OUTCOMES.value:
        raise app.UsageError("--pilot_only and --outcomes each stop after their own table; "
                             "give one")
    try:
        config = synthesis.GenerationConfig(
            objects=chosen_objects(), target_grasps=_TARGET.value,
            max_attempts=_MAX_ATTEMPTS.value, chunk_size=_CHUNK.value, workers=_WORKERS.value,
            seed=_SEED.value, contact_clouds=_CONTACT.value, haptic_pairs=_HAPTIC.value,
            num_points=_POINTS.value, pilot=set_back.Pilot(attempts=_PILOT.value))
    except ValueError as e:
        raise app.UsageError(str(e))
    try:
        _build(config)
    except (synthesis.GenerationError, set_back.PilotError) as e:
        raise app.UsageError(str(e)) from e  # a file on disk that cannot be used: named


def _build(config):
    start = time.time()
    if _PILOT_ONLY.value or _OUTCOMES.value:
        if _OUTCOMES.value:
            totals = synthesis.outcomes(_OUT.value, config, _OUTCOMES.value)
            table = synthesis.outcome_table(_OUT.value, config, totals)
            title, text = "How grasp attempts end", _OUTCOMES_TEXT
        else:
            table = synthesis.pilot_table(config, synthesis.choose_bands(_OUT.value, config))
            title, text = "The set-back pilot", _PILOT_TEXT
        print(table)
        if _OUT_TABLE.value:
            _write_report(_OUT_TABLE.value, title, text, table, time.time() - start)
        return
    stats = synthesis.generate(_OUT.value, config)
    synthesis.assemble_all(_OUT.value, config)
    wall = time.time() - start
    path = synthesis.write_stats(_OUT.value, list(stats.values()), wall)
    print(path.read_text())
    if _FIGURES.value:
        from synergy_suite.data import figures
        try:
            images, clouds = {}, {}
            for obj in config.objects:
                name = synthesis.label(obj)
                grasp_set = synthesis.kept_grasps(_OUT.value, obj, config)
                images[name] = figures.render_grasps(
                    obj, grasp_set["seeds"][:3], synthesis.chosen_band(_OUT.value, obj, config))
                clouds[name] = (synthesis.object_mesh(obj).vertices,
                                grasp_set["contact_maps"][0].astype(float))
            figures.grasp_sheet(f"{_OUT.value}/grasps.png",
                                [synthesis.label(o) for o in config.objects], images, clouds)
            print(f"wrote {_OUT.value}/grasps.png")
        except Exception as e:  # rendering needs EGL/OSMesa; the datasets are already written
            print(f"figures skipped: {type(e).__name__}: {e}")


if __name__ == "__main__":
    cli.run(main)
