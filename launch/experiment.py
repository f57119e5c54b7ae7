"""The synergy-vs-standard experiment: the paper's Table 2 and Figure 5, by one recipe.

    python launch/experiment.py                      # six objects x 2 spaces x 3 seeds
    python launch/experiment.py --objects=apple --seeds=0 --out=/tmp/apple
    python launch/experiment.py --mesh=mug.stl --scale=0.001 --seeds=0

Trains every (object, action space, seed) with the recipe of launch/train.py
(--recipe; no per-object setting exists) in --workdir, one folder per run: a rerun
resumes unfinished runs and skips finished ones. Then writes to --out: table2.md
and results.csv (each policy scored as the recipe scores it, the paper's numbers
beside), teachers.md (each run's searched plan, the plan alone and the policy),
figure5.png (learning curves), frames_<object>.png and experiment.json (versions).
A --mesh in a synergy space gets its grasp data and synergy space first, as
train.py builds them (--objects_cache, models/on_demand.py).
"""

import csv
import dataclasses
import io
import json
import os
import platform
import shlex
import sys
import time

import synergy_suite  # noqa: F401  first: picks MUJOCO_GL before dm_control loads
from absl import app, flags

from synergy_suite import cli, fileio, tasks, versions
from synergy_suite.agents import experiment
from synergy_suite.agents.npg import config as config_lib
from synergy_suite.models import on_demand
from synergy_suite.tasks import action_spaces, objects, physics

_OUT = flags.DEFINE_string("out", "results/experiment", "Tables and figures.")
_WORKDIR = flags.DEFINE_string("workdir", "runs/experiment", "One folder per run.")
_RECIPE = flags.DEFINE_enum("recipe", config_lib.DEFAULT_RECIPE, list(config_lib.RECIPES),
                            "The recipe of every run (launch/train.py --help).")
_OBJECTS = flags.DEFINE_list("objects", list(objects.NAMES), "Objects (with --mesh and no "
                             "--objects: the mesh alone).")
_MESH_OBJECT = cli.define_mesh_flags()
_OBJECT_BUILD = cli.define_object_build_flags()
_SPACES = flags.DEFINE_list("action_spaces", list(experiment.ExperimentConfig.action_spaces),
                            "Action spaces.")
_SEEDS = flags.DEFINE_list("seeds", ["0", "1", "2"], "Seeds.")
_NUM_ACTORS = flags.DEFINE_integer("num_actors", 2, "Actor processes.")
_SYNERGY_DIR = flags.DEFINE_string("synergy_dir", "", "Synergy bundles (default: shipped).")
_PHYSICS = flags.DEFINE_enum("physics", physics.DEFAULT_SCENE, list(physics.SCENES),
                             "The physics scene (tasks/physics.py).")
_FRAMES = flags.DEFINE_bool("frames", True, "Render a frame strip per object.")
# The budget (None: the recipe's), the same for every run.
_ITERATIONS = flags.DEFINE_integer("iterations", None, "NPG iterations per run.")
_EPISODES = flags.DEFINE_integer("episodes_per_iteration", None, "Episodes per iteration.")
_TIME_LIMIT = flags.DEFINE_integer("time_limit", None, "Steps per training episode.")
_EVAL_EVERY = flags.DEFINE_integer("eval_every", None, "Evaluate every N iterations.")
_EVAL_EPISODES = flags.DEFINE_integer("eval_episodes", None, "Episodes per evaluation.")
_FINAL_TIME_LIMIT = flags.DEFINE_integer("final_time_limit", None,
                                         "Steps per episode of the final evaluation.")
_FINAL_EPISODES = flags.DEFINE_integer("final_episodes", None, "Final evaluation episodes.")


def config_from_flags() -> experiment.ExperimentConfig:
    try:
        objects.check_names(_OBJECTS.value)
        mesh = _MESH_OBJECT()
        chosen = (tuple(_OBJECTS.value) if mesh is None or flags.FLAGS["objects"].present
                  else ())
        if mesh is not None:
            chosen += (mesh,)
        for space in _SPACES.value:
            action_spaces.check_name(space)
        try:
            seeds = tuple(int(s) for s in _SEEDS.value)
        except ValueError:
            raise ValueError(f"--seeds must be integers, got {_SEEDS.value}") from None
        return experiment.ExperimentConfig(
            workdir=_WORKDIR.value, recipe=_RECIPE.value, objects=chosen,
            action_spaces=tuple(_SPACES.value), seeds=seeds, num_actors=_NUM_ACTORS.value,
            synergy_dir=_SYNERGY_DIR.value, physics=_PHYSICS.value,
            iterations=_ITERATIONS.value, episodes_per_iteration=_EPISODES.value,
            time_limit=_TIME_LIMIT.value, eval_every=_EVAL_EVERY.value,
            eval_episodes=_EVAL_EPISODES.value, final_time_limit=_FINAL_TIME_LIMIT.value,
            final_episodes=_FINAL_EPISODES.value)
    except (ValueError, TypeError, tasks.MeshError) as e:
        raise app.UsageError(str(e))


def with_object_bundles(config: experiment.ExperimentConfig) -> experiment.ExperimentConfig:
    """`config` with a synergy space for each mesh that a synergy-space run needs and
    --synergy_dir does not give: found in --objects_cache, or built there."""
    if config.synergy_dir or set(config.action_spaces) == {"joints"}:
        return config
    meshes = [o for o in config.objects if not isinstance(o, str)]
    if not meshes:
        return config
    try:
        cache, settings = _OBJECT_BUILD()
        bundles = tuple((m.label, str(on_demand.synergy_bundle(m, cache, settings)))
                        for m in meshes)
    except (ValueError, *on_demand.build_errors()) as e:  # a bad budget, or a failed build
        raise app.UsageError(str(e)) from e
    return dataclasses.replace(config, object_bundles=bundles)


def main(argv):
    del argv
    config = with_object_bundles(config_from_flags())
    start = time.time()
    results = []
    for k, (name, space, seed) in enumerate(config.runs()):
        print(f"[{k + 1}/{len(config.runs())}] {experiment.label(name)} {space} seed {seed}",
              flush=True)
        try:
            results.append(experiment.run_one(config, name, space, seed))
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the runs' own checkpoints keep them
            command = " ".join(shlex.quote(a) for a in ["python", *sys.argv])
            cli.exit_interrupted(f"stopped: {k} of {len(config.runs())} runs finished, the "
                                 f"others keep what they saved in {config.workdir}. Resume "
                                 f"with: {command}")
    wall = time.time() - start
    os.makedirs(_OUT.value, exist_ok=True)
    table = experiment.table2(config, results)
    fileio.atomic_write(os.path.join(_OUT.value, "table2.md"), table.encode())
    buffer = io.StringIO()
    # Every key of every result: older results lack `iterations`.
    fields = list(dict.fromkeys(key for result in results for key in result))
    writer = csv.DictWriter(buffer, fieldnames=fields)
    writer.writeheader()
    writer.writerows(results)
    fileio.atomic_write(os.path.join(_OUT.value, "results.csv"), buffer.getvalue().encode())
    if config.example.teacher != "default":
        fileio.atomic_write(os.path.join(_OUT.value, "teachers.md"),
                            experiment.teacher_table(config).encode())
    experiment.figure5(config, os.path.join(_OUT.value, "figure5.png"))
    # Before the frame strips, the slowest part: an interruption there leaves it true.
    fileio.atomic_write(os.path.join(_OUT.value, "experiment.json"), json.dumps(dict(
        config={k: list(v) if isinstance(v, tuple) else v
                for k, v in vars(config).items()},
        run_config=dataclasses.asdict(config.example), versions=versions.report(),
        steps_per_run=config.steps_per_run, wall_seconds_this_session=wall,
        # per run: the wall time of the session that finished it
        run_wall_seconds=sum(r.get("wall_seconds_last_session", 0.0) for r in results),
        machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"),
        indent=1, default=dataclasses.asdict).encode())  # a MeshObject: its fields
    if _FRAMES.value:
        for name in config.objects:
            experiment.frame_strip(config, name, os.path.join(
                _OUT.value, f"frames_{experiment.label(name)}.png"))
    print(table)


if __name__ == "__main__":
    cli.run(main)
