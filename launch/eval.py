"""Evaluate a policy on a relocate task, without a viewer.

    python launch/eval.py --task=relocate_flashlight --policy=random --episodes=100
    python launch/eval.py --task=all --policy=home --episodes=10
    python launch/eval.py --task=relocate_apple --video=apple.mp4

    python launch/eval.py --checkpoint=runs/relocate_apple_joints_seed0/checkpoint.pkl

    python launch/eval.py --task=all --policy=scripted --action_space=synergy_closure

Policies: `random` (uniform actions), `zero` (the all-zeros action, which
commands every actuator's mid-range), `home` (holds the start pose; joints
only), `scripted` (hover, descend, close, carry: what the action space allows
before any learning, from privileged state; `tasks/scripted_policy.py`); or a
trained NPG checkpoint (its deterministic mean policy, on its own task).
"""

import os

from absl import app, flags

import synergy_suite  # noqa: F401  picks MUJOCO_GL before dm_control loads
from synergy_suite import evaluation, tasks
from synergy_suite.agents.npg import acting, builder

_TASK = flags.DEFINE_string("task", "relocate_flashlight",
                            f"Task name, or 'all'. Known: {', '.join(tasks.ALL)}.")
_POLICY = flags.DEFINE_enum("policy", "random", ["random", "zero", "home", "scripted"],
                            "Policy.")
_ACTION_SPACE = flags.DEFINE_enum("action_space", "joints", list(tasks.ACTION_SPACES),
                                  "Action space of the task (a checkpoint brings its own).")
_EPISODES = flags.DEFINE_integer("episodes", 100, "Episodes per task.")
_SEED = flags.DEFINE_integer("seed", 0, "Seed of the environment and the policy.")
_TIME_LIMIT = flags.DEFINE_integer("time_limit", 200, "Control steps per episode.")
_VIDEO = flags.DEFINE_string("video", None, "Write the first episode(s) to this mp4 "
                             "(offscreen: MUJOCO_GL=egl, the default, or osmesa).")
_VIDEO_EPISODES = flags.DEFINE_integer("video_episodes", 1, "Episodes in the video.")
_CAMERA = flags.DEFINE_string("camera", "fixed", "Camera: fixed, front or side.")
_CHECKPOINT = flags.DEFINE_string("checkpoint", None, "An NPG checkpoint.pkl (or its "
                                  "workdir): evaluates its mean policy on its task.")


def _policy(name, env, seed):
    spec = env.action_spec()
    if name == "random":
        return evaluation.random_policy(spec, seed)
    if name == "zero":
        return evaluation.constant_policy(spec.generate_value())
    if name == "scripted":
        from synergy_suite.tasks import scripted_policy
        return scripted_policy.ScriptedRelocatePolicy(env)
    if env.task.action_space.name != "joints":
        raise app.UsageError("--policy=home needs --action_space=joints")
    env.reset()  # compiles the model, so the home controls are known
    task = env.task
    return evaluation.constant_policy(
        task.action_space.from_control(task.hand.home_control(env.physics)))


def _checkpoint_policy(path):
    """(the run's TrainConfig, policy) of a training checkpoint."""
    from synergy_suite.agents.npg import training  # reads the pickle; no JAX needed

    if os.path.isdir(path):
        path = os.path.join(path, training.CHECKPOINT_NAME)
    try:
        state = training.load_checkpoint(path)
    except (FileNotFoundError, training.CheckpointError) as e:
        raise app.UsageError(str(e)) from e
    config = training.config_from_dict(state["config"])
    policy = acting.NumpyPolicy(state["policy"])
    act = lambda timestep: policy.mean(acting.flatten_observation(timestep.observation))
    return config, act


def main(argv):
    del argv
    if _CHECKPOINT.value:
        config, policy = _checkpoint_policy(_CHECKPOINT.value)
        task = config.task
        # The run's own task, action space and observations (e.g. observe_time).
        env = builder.make_env_factory(config)(seed=_SEED.value)
        result = evaluation.evaluate(env, policy, _EPISODES.value, video_path=_VIDEO.value,
                                     video_episodes=_VIDEO_EPISODES.value,
                                     camera=_CAMERA.value)
        print(f"{task}  policy={_CHECKPOINT.value}  {result.summary()}", flush=True)
        return
    names = tasks.ALL if _TASK.value == "all" else [_TASK.value]
    for name in names:
        try:
            env = tasks.load(name, seed=_SEED.value, time_limit=_TIME_LIMIT.value,
                             action_space=_ACTION_SPACE.value)
        except ValueError as e:  # unknown task, bad time limit: say so, no traceback
            raise app.UsageError(str(e)) from e
        video = _VIDEO.value
        if video and len(names) > 1:
            stem, ext = video.rsplit(".", 1) if "." in video else (video, "mp4")
            video = f"{stem}_{name}.{ext}"
        result = evaluation.evaluate(
            env, _policy(_POLICY.value, env, _SEED.value), _EPISODES.value,
            video_path=video, video_episodes=_VIDEO_EPISODES.value, camera=_CAMERA.value)
        print(f"{name}  policy={_POLICY.value}  action_space={_ACTION_SPACE.value}  "
              f"{result.summary()}", flush=True)
        if video:
            print(f"video: {video}")


if __name__ == "__main__":
    app.run(main)
