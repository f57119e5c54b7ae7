"""Train an NPG policy on a relocate task.

    python launch/train.py --task=relocate_flashlight
    python launch/train.py --task=relocate_apple --preset=paper --num_actors=16
    python launch/train.py --executor=ray --ray_address=auto --num_actors=64

Re-running with the same --workdir resumes from its last checkpoint.
Flags -> TrainConfig -> environment factory -> executor (actors) -> learner ->
training loop (checkpoints, CSV, TensorBoard, learning-curve PNG).
"""

import dataclasses
import os

from absl import app, flags

import synergy_suite  # noqa: F401  picks MUJOCO_GL before dm_control loads
from synergy_suite import cli, tasks
from synergy_suite.tasks import physics, relocate
from synergy_suite.agents import executors
from synergy_suite.agents.npg import builder, config as config_lib, teacher, training

_PRESET = flags.DEFINE_enum("preset", "default", list(config_lib.PRESETS),
                            "default: sized for ~1 hour on 2 cores; paper: 5000 iterations "
                            "x 200 episodes x horizon 1000. Explicit flags override it.")
_TASK = flags.DEFINE_string("task", "relocate_flashlight", f"One of {', '.join(tasks.ALL)}.")
_ACTION_SPACE = flags.DEFINE_enum(
    "action_space", "synergy", ["synergy", "synergy_closure", "pca", "joints"],
    "synergy: z + arm/wrist, fingers = R(z) (the paper's method); synergy_closure: plus a "
    "closure value; pca: 4 eigengrasps + arm/wrist; joints: 30 actuator commands.")
_SYNERGY_DIR = flags.DEFINE_string("synergy_dir", "", "Synergy bundles (a bundle or a folder "
                                   "of <object>_z4 bundles); default: the shipped ones.")
_SEED = flags.DEFINE_integer("seed", 0, "Seed of everything in the run.")
_ITERATIONS = flags.DEFINE_integer("iterations", None, "NPG iterations (preset).")
_EPISODES = flags.DEFINE_integer("episodes_per_iteration", None, "Episodes per iteration.")
_TIME_LIMIT = flags.DEFINE_integer("time_limit", None, "Control steps per episode.")
_NUM_ACTORS = flags.DEFINE_integer("num_actors", 2, "Actor processes (or Ray actors).")
_EXECUTOR = flags.DEFINE_enum("executor", "process", ["local", "process", "ray"],
                              "Where actors run.")
_RAY_ADDRESS = flags.DEFINE_string("ray_address", "", "Ray cluster address ('' = local).")
_WORKDIR = flags.DEFINE_string("workdir", None, "Checkpoints and logs "
                               "(default: runs/<task>_<action_space>_seed<seed>).")
_EVAL_EVERY = flags.DEFINE_integer("eval_every", 25, "Evaluate every N iterations.")
_EVAL_EPISODES = flags.DEFINE_integer("eval_episodes", 100, "Episodes per evaluation.")
_CHECKPOINT_EVERY = flags.DEFINE_integer("checkpoint_every", 5, "Checkpoint every N.")
_STEP_SIZE = flags.DEFINE_float("step_size", 0.05, "NPG normalized step size (delta).")
_INIT_LOG_STD = flags.DEFINE_float("init_log_std", 0.0, "Initial policy log-std (mjrl: 0).")
_MIN_LOG_STD = flags.DEFINE_float("min_log_std", -3.0, "Floor of the policy log-std (mjrl: "
                                  "-3); at most --init_log_std.")
_DEMOS = flags.DEFINE_integer("demo_episodes", 0, "0: from scratch (the paper). N > 0: N "
                              "scripted demonstrations in the action space, for behaviour "
                              "cloning and DAPG's augmented gradient (our extension).")
_DAGGER_ROUNDS = flags.DEFINE_integer("dagger_rounds", 0, "DAgger rounds after the cloning "
                                      "(needs --demo_episodes).")
_DAGGER_EPISODES = flags.DEFINE_integer("dagger_episodes", 30, "Episodes per DAgger round.")
_OBSERVE_TIME = flags.DEFINE_bool("observe_time", False, "Add the observation time_fraction "
                                  "(off in the paper; clones of the timed scripted plan "
                                  "need it).")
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
_RESIDUAL = flags.DEFINE_bool("residual", False, "The policy's action is added to the "
                              "--teacher's plan's (residual policy learning, our extension): "
                              "it starts as the teacher. Without --demo_episodes; with "
                              "--observe_time, as the plan is timed.")


def config_from_flags() -> config_lib.TrainConfig:
    preset = config_lib.PRESETS[_PRESET.value]
    pick = lambda flag, key: flag.value if flag.value is not None else preset[key]
    return config_lib.TrainConfig(
        task=_TASK.value, action_space=_ACTION_SPACE.value, synergy_dir=_SYNERGY_DIR.value,
        seed=_SEED.value,
        iterations=pick(_ITERATIONS, "iterations"),
        episodes_per_iteration=pick(_EPISODES, "episodes_per_iteration"),
        time_limit=pick(_TIME_LIMIT, "time_limit"), num_actors=_NUM_ACTORS.value,
        executor=_EXECUTOR.value, ray_address=_RAY_ADDRESS.value,
        eval_every=_EVAL_EVERY.value, eval_episodes=_EVAL_EPISODES.value,
        checkpoint_every=_CHECKPOINT_EVERY.value, demo_episodes=_DEMOS.value,
        dagger_rounds=_DAGGER_ROUNDS.value, dagger_episodes=_DAGGER_EPISODES.value,
        observe_time=_OBSERVE_TIME.value, clock_steps=_CLOCK_STEPS.value,
        contact_cone=_CONTACT_CONE.value, physics=_PHYSICS.value,
        teacher=_TEACHER.value, residual=_RESIDUAL.value,
        npg=dataclasses.replace(config_lib.NPGConfig(), step_size=_STEP_SIZE.value,
                                init_log_std=_INIT_LOG_STD.value,
                                min_log_std=_MIN_LOG_STD.value, bc_epochs=_BC_EPOCHS.value,
                                policy_hidden=config_lib.layer_widths(_POLICY_HIDDEN.value)))


def main(argv):
    del argv
    try:
        config = config_from_flags()
        # Validates names and loads the synergy bundle (before any teacher trials).
        builder.make_env_factory(dataclasses.replace(config, residual=False))()
    except (ValueError, TypeError) as e:
        raise app.UsageError(str(e)) from e
    workdir = _WORKDIR.value or os.path.join(
        "runs", f"{config.task}_{config.action_space}_seed{config.seed}")
    try:  # a residual run's teacher chooses its plan here, kept in the workdir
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
    try:
        history = loop.run()
    finally:
        loop.close()
    last = history[-1]
    print(f"{config.task}: iteration {last['iteration']}, {int(last['env_steps'])} steps, "
          f"eval success {100 * last['eval_success_rate']:.1f} %, "
          f"eval return {last['eval_return']:.2f}")
    print(f"workdir: {workdir} (checkpoint.pkl, progress.csv, tensorboard/, "
          f"learning_curve.png)")


if __name__ == "__main__":
    cli.run(main)
