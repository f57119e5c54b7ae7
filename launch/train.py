"""Train a policy on a relocate task: `--recipe` chooses every setting but the task.

    python launch/train.py --task=relocate_flashlight
    python launch/train.py --task=relocate_apple --action_space=joints --seed=1
    python launch/train.py --task=relocate_apple --recipe=scratch --action_space=synergy  # the paper
    python launch/train.py --task=relocate_apple --recipe=dapg       # demonstrations
    python launch/train.py --task=relocate_apple --recipe=curriculum # acts alone
    python launch/train.py --executor=ray --ray_address=auto --num_actors=64
    python launch/train.py --mesh=mug.stl --scale=0.001     # builds its synergy space once

The default recipe, `residual`, runs three stages: teacher search (the scripted
plan, chosen by trial on the run's own tuning episodes), NPG on a residual policy
that starts as that plan, and a final evaluation at the paper's 1000 steps.
With --mesh in a synergy space and no --synergy_dir, two stages come first: the
mesh's grasp data and its synergy space, built once into --objects_cache (one
folder per mesh content and settings; models/on_demand.py) and found there by
later runs. Ctrl-C or SIGTERM stops it at once; the same command resumes from the last
checkpoint (every --checkpoint_every iterations) in --workdir.
"""

import dataclasses
import os
import shlex
import sys

from absl import app, flags

import synergy_suite  # noqa: F401  picks MUJOCO_GL before dm_control loads
from synergy_suite import cli, tasks
from synergy_suite.tasks import mesh_object, physics, relocate
from synergy_suite.agents import executors
from synergy_suite.agents.npg import builder, config as config_lib, training
from synergy_suite.experts import search as teacher
from synergy_suite.models import on_demand

_RECIPE = flags.DEFINE_enum(
    "recipe", config_lib.DEFAULT_RECIPE, list(config_lib.RECIPES),
    "residual: a residual NPG policy on the plan a teacher search chooses, scored at 1000 "
    "steps with re-grasps (the default); scratch: the paper's NPG from scratch, about an "
    "hour on 2 cores; paper: the same at the paper's 5000 x 200 x 1000 budget; dapg: "
    "behaviour cloning on scripted demonstrations, then NPG; curriculum: a policy acting "
    "alone, from start states along the teacher's successful episodes, late to early. "
    "Flags given override it.")
_TASK = flags.DEFINE_string("task", "relocate_flashlight", f"One of {', '.join(tasks.ALL)}.")
_MESH_OBJECT = cli.define_mesh_flags()
_ACTION_SPACE = flags.DEFINE_enum(
    "action_space", config_lib.TrainConfig.action_space,
    ["synergy_grip", "synergy", "pca", "joints"],
    "synergy_grip (the default): z + a grip from the open hand (-1) through R(z) (0) to a "
    "squeeze past it (+1) + arm/wrist; synergy: the paper's, z + arm/wrist, fingers = R(z); "
    "pca: 4 eigengrasps + arm/wrist; joints: 30 actuator commands.")
_SYNERGY_DIR = flags.DEFINE_string("synergy_dir", "", "Synergy bundles (a bundle or a folder "
                                   "of <object>_z4 bundles); default: the shipped ones.")
_OBJECT_BUILD = cli.define_object_build_flags()
_SEED = flags.DEFINE_integer("seed", 0, "Seed of everything in the run.")
_NUM_ACTORS = flags.DEFINE_integer("num_actors", 2, "Actor processes (or Ray actors).")
_EXECUTOR = flags.DEFINE_enum("executor", "process", ["local", "process", "ray"],
                              "Where actors run.")
_RAY_ADDRESS = flags.DEFINE_string("ray_address", "", "Ray cluster address ('' = local).")
_WORKDIR = flags.DEFINE_string("workdir", None, "Checkpoints and logs "
                               "(default: runs/<task>_<action_space>_seed<seed>).")
_EVAL_EPISODES = flags.DEFINE_integer("eval_episodes", 100, "Episodes per evaluation.")
_CHECKPOINT_EVERY = flags.DEFINE_integer("checkpoint_every", 5, "Checkpoint every N.")
_PHYSICS = flags.DEFINE_enum("physics", physics.DEFAULT_SCENE, list(physics.SCENES),
                             "The physics scene (tasks/physics.py): fast (2 physics steps "
                             "of 5 ms per control step) or dapg (DAPG's 5 of 2 ms).")
_POLICY_HIDDEN = flags.DEFINE_list("policy_hidden", ["64", "64"], "Widths of the policy's "
                                    "hidden layers (the paper: 64,64).")

# Settings of the recipe (None: the recipe's value).
_ITERATIONS = flags.DEFINE_integer("iterations", None, "NPG iterations.")
_EPISODES = flags.DEFINE_integer("episodes_per_iteration", None, "Episodes per iteration.")
_TIME_LIMIT = flags.DEFINE_integer("time_limit", None, "Control steps per episode.")
_EVAL_EVERY = flags.DEFINE_integer("eval_every", None, "Evaluate every N iterations.")
_FINAL_TIME_LIMIT = flags.DEFINE_integer(
    "final_time_limit", None, "Steps per episode of the final evaluation (0: none).")
_FINAL_RETRIES = flags.DEFINE_integer(
    "final_retries", None, "Re-grasps the residual's plan may make at the final evaluation.")
_FINAL_EPISODES = flags.DEFINE_integer("final_episodes", None, "Final evaluation episodes.")
_SELECT_EPISODES = flags.DEFINE_integer(
    "select_episodes", None, "A residual run's episodes (its own, at the final horizon) on "
    "which its plan alone replaces the policy where it does better (0: no choice).",
    lower_bound=0)
_STEP_SIZE = flags.DEFINE_float("step_size", None, "NPG normalized step size (delta).")
_INIT_LOG_STD = flags.DEFINE_float("init_log_std", None, "Initial policy log-std.")
_MIN_LOG_STD = flags.DEFINE_float("min_log_std", None, "Floor of the policy log-std; at "
                                  "most --init_log_std.")
_DEMOS = flags.DEFINE_integer("demo_episodes", None, "Scripted demonstrations for behaviour "
                              "cloning and DAPG's augmented gradient (0: none).")
_OBSERVE_TIME = flags.DEFINE_bool("observe_time", None, "Add the observation time_fraction "
                                  "(off in the paper; a policy acting on a timed plan needs it).")
_CLOCK_STEPS = flags.DEFINE_integer("clock_steps", None, "With --observe_time: the steps "
                                    "time_fraction counts over, 1 after them (0: the time "
                                    "limit).")
_CONTACT_CONE = flags.DEFINE_enum("contact_cone", None, list(relocate.CONTACT_CONES),
                                  "MuJoCo's friction cone (DAPG's scene: pyramidal).")
_TEACHER = flags.DEFINE_enum("teacher", None, list(teacher.TEACHERS), teacher.HELP)
_SEARCH_BUDGET = flags.DEFINE_float(
    "search_budget", None, "With --teacher=search: its episodes and finalists as a share of "
    "the default search's (0.25: about a quarter of its time, a noisier choice).")
_BC_EPOCHS = flags.DEFINE_integer("bc_epochs", None, "Epochs of each behaviour-cloning fit.")
_CURRICULUM_STAGES = flags.DEFINE_integer(
    "curriculum_stages", None, "Stages of the start-state curriculum (0: none; the last "
    "starts at the task's own initial states).", lower_bound=0)
_CURRICULUM_THRESHOLD = flags.DEFINE_float(
    "curriculum_threshold", None, "Training success from the current starts that moves "
    "them earlier.")
_CURRICULUM_EPISODES = flags.DEFINE_integer(
    "curriculum_episodes", None, "Teacher episodes recorded for the curriculum's starts "
    "(its successful ones are used).", lower_bound=1)
_RESIDUAL = flags.DEFINE_bool("residual", None, "The policy's action is added to the "
                              "--teacher's plan's: it starts as the teacher.")
_INCREMENTAL = flags.DEFINE_bool("incremental", None, "The policy's action is added to the "
                                 "command in force, which it observes "
                                 "(synergy_suite/tasks/incremental.py).")


def config_from_flags() -> config_lib.TrainConfig:
    mesh = _MESH_OBJECT()
    return config_lib.recipe_config(
        _RECIPE.value, task=_TASK.value if mesh is None else mesh.task_name, mesh=mesh,
        action_space=_ACTION_SPACE.value,
        synergy_dir=_SYNERGY_DIR.value, seed=_SEED.value, num_actors=_NUM_ACTORS.value,
        executor=_EXECUTOR.value, ray_address=_RAY_ADDRESS.value,
        eval_episodes=_EVAL_EPISODES.value, checkpoint_every=_CHECKPOINT_EVERY.value,
        physics=_PHYSICS.value, iterations=_ITERATIONS.value,
        episodes_per_iteration=_EPISODES.value, time_limit=_TIME_LIMIT.value,
        eval_every=_EVAL_EVERY.value, final_time_limit=_FINAL_TIME_LIMIT.value,
        final_retries=_FINAL_RETRIES.value, final_episodes=_FINAL_EPISODES.value,
        select_episodes=_SELECT_EPISODES.value,
        demo_episodes=_DEMOS.value,
        observe_time=_OBSERVE_TIME.value, clock_steps=_CLOCK_STEPS.value,
        contact_cone=_CONTACT_CONE.value, teacher=_TEACHER.value,
        search_budget=_SEARCH_BUDGET.value,
        residual=_RESIDUAL.value,
        incremental=_INCREMENTAL.value,
        curriculum_stages=_CURRICULUM_STAGES.value,
        curriculum_threshold=_CURRICULUM_THRESHOLD.value,
        curriculum_episodes=_CURRICULUM_EPISODES.value,
        npg=dict(step_size=_STEP_SIZE.value, init_log_std=_INIT_LOG_STD.value,
                 min_log_std=_MIN_LOG_STD.value, bc_epochs=_BC_EPOCHS.value,
                 policy_hidden=config_lib.layer_widths(_POLICY_HIDDEN.value)))


def _object_build(config: config_lib.TrainConfig):
    """(cache folder, settings) of the on-demand build, or None where the run has its
    bundle already."""
    if config.mesh is None or config.action_space == "joints" or config.synergy_dir:
        return None
    return _OBJECT_BUILD()


def _resume_hint(workdir: str, object_folder=None) -> str:
    command = " ".join(shlex.quote(a) for a in ["python", *sys.argv])
    if object_folder is not None:
        return (f"stopped while building the object: what is built is kept in "
                f"{object_folder}. Resume with: {command}")
    try:
        done = training.load_checkpoint(os.path.join(workdir, training.CHECKPOINT_NAME))
        kept = f"the checkpoint at iteration {done['iteration']} keeps the run"
    except (OSError, training.CheckpointError):
        trials = len(teacher.TrialJournal(os.path.join(workdir, teacher.TRIALS_NAME)))
        if os.path.exists(os.path.join(workdir, teacher.FILE_NAME)):
            kept = "the teacher search is kept, no NPG iteration yet"
        elif trials:
            kept = f"the teacher search's {trials} finished trials are kept"
        else:
            kept = "nothing was kept yet"
    return f"stopped: {kept}. Resume with: {command}"


def _build_object(config, object_build):
    """The run's config with the synergy bundle of its mesh, built on demand."""
    cache, settings = object_build
    try:
        bundle = on_demand.synergy_bundle(config.mesh, cache, settings)
    except KeyboardInterrupt:
        folder = on_demand.object_folder(cache, config.mesh, settings)
        cli.exit_interrupted(_resume_hint("", folder))
    except on_demand.build_errors() as e:
        raise app.UsageError(f"building {config.mesh.label}'s synergy space: {e}") from e
    config = dataclasses.replace(config, synergy_dir=str(bundle))
    try:
        builder.make_env_factory(dataclasses.replace(config, residual=False))()
    except (ValueError, TypeError, tasks.MeshError) as e:
        raise app.UsageError(str(e)) from e
    return config


def main(argv):
    del argv
    try:
        config = config_from_flags()
        if config.mesh is not None:
            print(mesh_object.rest_report(config.mesh), file=sys.stderr)
        object_build = _object_build(config)
        if object_build is None:
            # Validates names and loads the synergy bundle (before any teacher trials).
            builder.make_env_factory(dataclasses.replace(config, residual=False))()
    except (ValueError, TypeError, tasks.MeshError) as e:
        raise app.UsageError(str(e)) from e
    workdir = _WORKDIR.value or os.path.join(
        "runs", f"{config.task}_{config.action_space}_seed{config.seed}")
    print(f"{config.task}, {config.action_space} space, recipe {_RECIPE.value}, seed "
          f"{config.seed}: workdir {workdir}", file=sys.stderr)
    if object_build is not None:
        config = _build_object(config, object_build)
    executor = None
    try:
        try:  # stage 1: a residual run's teacher chooses its plan, kept in the workdir
            env_factory = builder.make_env_factory(config, workdir, progress=True)
        except teacher.TeacherError as e:
            raise app.UsageError(str(e)) from e
        executor = executors.make(config.executor, env_factory, config.num_actors,
                                  config.ray_address)
        try:
            loop = training.TrainingLoop(config, workdir, env_factory, executor)
        except training.CheckpointError as e:
            executor.close()
            raise app.UsageError(str(e)) from e
        history = loop.run()  # stage 2: NPG
        final = loop.final_evaluation()  # stage 3: (a residual run) policy or plan; stage 4
    except KeyboardInterrupt:
        if executor is not None:
            executor.close(terminate=True)
        cli.exit_interrupted(_resume_hint(workdir))
    loop.close()
    last = history[-1]
    print(f"{config.task}: iteration {last['iteration']}, {int(last['env_steps']):,} NPG "
          f"env steps, evaluation success {100 * last['eval_success_rate']:.1f} % at "
          f"{config.time_limit} steps")
    if final is not None and final.get("kept"):
        print(f"kept the {final['kept']} (policy against plan alone, "
              f"{config.select_episodes} episodes of its own, selection.json)")
    if final is not None:
        print(f"final evaluation: {100 * final['success_rate']:.1f} % success, return "
              f"{final['mean_return']:.1f}, {final['episodes']} episodes of "
              f"{final['time_limit']} steps (re-grasps {final['retries']})")
        if final.get("outcomes"):
            print("outcomes: " + ", ".join(f"{name} {count}"
                                           for name, count in final["outcomes"].items()))
    print(f"workdir: {workdir} (checkpoint.pkl, progress.csv, final.json, tensorboard/, "
          f"learning_curve.png)")


if __name__ == "__main__":
    cli.run(main)
