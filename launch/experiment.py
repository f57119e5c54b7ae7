"""The synergy-vs-standard experiment: the paper's Table 2 and Figure 5, on a budget.

    python launch/experiment.py --out=results/experiment

Trains every (object, action space, seed) with NPG in --workdir (one folder per
run; a rerun resumes unfinished runs and skips finished ones), then writes to
--out: table2.md and results.csv (final deterministic success on
--eval_episodes episodes, the paper's numbers beside), figure5.png (learning
curves) and frames_<object>.png (one episode per action space).
"""

import csv
import io
import json
import os
import platform
import time

import synergy_suite  # noqa: F401  first: picks MUJOCO_GL before dm_control loads
from absl import app, flags

from synergy_suite import cli, fileio
from synergy_suite.agents import experiment
from synergy_suite.agents.npg import config as config_lib, teacher
from synergy_suite.tasks import action_spaces, objects, physics, relocate

_OUT = flags.DEFINE_string("out", "results/experiment", "Tables and figures.")
_WORKDIR = flags.DEFINE_string("workdir", "runs/experiment", "One folder per run.")
_OBJECTS = flags.DEFINE_list("objects", list(objects.NAMES), "Objects.")
_SPACES = flags.DEFINE_list("action_spaces", ["synergy", "joints"], "Action spaces.")
_SEEDS = flags.DEFINE_list("seeds", ["0"], "Seeds.")
_ITERATIONS = flags.DEFINE_integer("iterations", 50, "NPG iterations per run.")
_EPISODES = flags.DEFINE_integer("episodes_per_iteration", 40, "Episodes per iteration.")
_TIME_LIMIT = flags.DEFINE_integer("time_limit", 200, "Steps per episode.")
_EVAL_EVERY = flags.DEFINE_integer("eval_every", 10, "Evaluate every N iterations.")
_EVAL_EPISODES = flags.DEFINE_integer("eval_episodes", 100, "Final evaluation episodes.")
_NUM_ACTORS = flags.DEFINE_integer("num_actors", 2, "Actor processes.")
_SYNERGY_DIR = flags.DEFINE_string("synergy_dir", "", "Synergy bundles (default: shipped).")
_FRAMES = flags.DEFINE_bool("frames", True, "Render a frame strip per object.")
_DEMOS = flags.DEFINE_integer("demo_episodes", 0, "0: NPG from scratch (the paper). N > 0: "
                              "N scripted demonstrations per run in its action space, for "
                              "behaviour cloning and DAPG's augmented gradient.")
_INIT_LOG_STD = flags.DEFINE_float("init_log_std", 0.0, "Initial policy log-std (mjrl: 0).")
_MIN_LOG_STD = flags.DEFINE_float("min_log_std", -3.0, "Floor of the policy log-std (mjrl: "
                                  "-3); at most --init_log_std.")
_DAGGER_ROUNDS = flags.DEFINE_integer("dagger_rounds", 0, "DAgger rounds after the cloning "
                                      "(needs --demo_episodes).")
_OBSERVE_TIME = flags.DEFINE_bool("observe_time", False, "Add the observation time_fraction "
                                  "(off in the paper).")
_CLOCK_STEPS = flags.DEFINE_integer("clock_steps", 0, "With --observe_time: the steps "
                                    "time_fraction counts over, 1 after them (0: the time "
                                    "limit). 200 keeps a plan timed for DAPG's horizon "
                                    "readable at --time_limit=1000.")
_CONTACT_CONE = flags.DEFINE_enum("contact_cone", "pyramidal", list(relocate.CONTACT_CONES),
                                  "MuJoCo's friction cone (DAPG's scene: pyramidal; the "
                                  "scripted hand lifts the camera about twice as often with "
                                  "elliptic).")
_PHYSICS = flags.DEFINE_enum("physics", physics.DEFAULT_SCENE, list(physics.SCENES),
                             "The physics scene (tasks/physics.py): fast (2 physics steps "
                             "of 5 ms per control step) or dapg (DAPG's 5 of 2 ms).")
_TEACHER = flags.DEFINE_enum("teacher", "default", list(teacher.TEACHERS), teacher.HELP)
_POLICY_HIDDEN = flags.DEFINE_list("policy_hidden", ["64", "64"], "Widths of the policy's "
                                    "hidden layers (the paper: 64,64).")
_BC_EPOCHS = flags.DEFINE_integer("bc_epochs", 5, "Epochs of each behaviour-cloning fit "
                                  "(DAPG: 5).")
_RESIDUAL = flags.DEFINE_bool("residual", False, "Each policy's action is added to its "
                              "--teacher's plan's (residual policy learning): it starts as "
                              "the teacher. Without --demo_episodes.")


def config_from_flags() -> experiment.ExperimentConfig:
    try:
        objects.check_names(_OBJECTS.value)
        for space in _SPACES.value:
            action_spaces.check_name(space)
        seeds = tuple(int(s) for s in _SEEDS.value)
        return experiment.ExperimentConfig(
            workdir=_WORKDIR.value, objects=tuple(_OBJECTS.value),
            action_spaces=tuple(_SPACES.value), seeds=seeds, iterations=_ITERATIONS.value,
            episodes_per_iteration=_EPISODES.value, time_limit=_TIME_LIMIT.value,
            eval_every=_EVAL_EVERY.value, eval_episodes=_EVAL_EPISODES.value,
            num_actors=_NUM_ACTORS.value, synergy_dir=_SYNERGY_DIR.value,
            demo_episodes=_DEMOS.value, init_log_std=_INIT_LOG_STD.value,
            min_log_std=_MIN_LOG_STD.value,
            dagger_rounds=_DAGGER_ROUNDS.value, observe_time=_OBSERVE_TIME.value,
            clock_steps=_CLOCK_STEPS.value, contact_cone=_CONTACT_CONE.value,
            physics=_PHYSICS.value,
            teacher=_TEACHER.value, bc_epochs=_BC_EPOCHS.value, residual=_RESIDUAL.value,
            policy_hidden=config_lib.layer_widths(_POLICY_HIDDEN.value))
    except ValueError as e:
        raise app.UsageError(str(e))


def main(argv):
    del argv
    config = config_from_flags()
    start = time.time()
    results = []
    for k, (name, space, seed) in enumerate(config.runs()):
        print(f"[{k + 1}/{len(config.runs())}] {name} {space} seed {seed}", flush=True)
        results.append(experiment.run_one(config, name, space, seed))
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
    if config.demo_episodes or config.residual:
        fileio.atomic_write(os.path.join(_OUT.value, "teachers.md"),
                            experiment.teacher_table(config).encode())
    experiment.figure5(config, os.path.join(_OUT.value, "figure5.png"))
    experiment.yaw_bin_figure(config, os.path.join(_OUT.value, "yaw_bins.png"))
    # Before the frame strips, the slowest part: an interruption there leaves it true.
    fileio.atomic_write(os.path.join(_OUT.value, "experiment.json"), json.dumps(dict(
        config={k: list(v) if isinstance(v, tuple) else v
                for k, v in vars(config).items()},
        steps_per_run=config.steps_per_run, wall_seconds_this_session=wall,
        # per run: the wall time of the session that finished it
        run_wall_seconds=sum(r.get("wall_seconds_last_session", 0.0) for r in results),
        machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"),
        indent=1).encode())
    if _FRAMES.value:
        for name in config.objects:
            experiment.frame_strip(config, name, os.path.join(_OUT.value, f"frames_{name}.png"))
    print(table)


if __name__ == "__main__":
    cli.run(main)
