"""Evaluate a policy on a relocate task, without a viewer.

    python launch/eval.py --task=relocate_flashlight --policy=random --episodes=100
    python launch/eval.py --task=all --policy=home --episodes=10
    python launch/eval.py --task=relocate_apple --video=apple.mp4
    python launch/eval.py --pretrained --task=relocate_flashlight --video=flashlight.mp4
    python launch/eval.py --mesh=mug.stl --scale=0.001 --policy=scripted --video=mug.mp4

    python launch/eval.py --checkpoint=runs/relocate_apple_joints_seed0/checkpoint.pkl
    python launch/eval.py --checkpoint=runs/relocate_apple_joints_seed0 --sample_log_std=-2.5

    python launch/eval.py --task=all --policy=scripted --action_space=synergy_grip

    python launch/eval.py --checkpoint=RUN_A,RUN_B --teacher_of=RUN_A,RUN_B --report=out.md
    python launch/eval.py --checkpoint=RUN_A --teacher_of=RUN_A --pose_plot=poses.png
    python launch/eval.py --teacher_of=RUN_A --plan_override=hover=0.05 --report=hover.md
    python launch/eval.py --teacher_of=RUN_A --contact_cone=elliptic

Policies: `random` (uniform actions), `zero` (the all-zeros action, which
commands every actuator's mid-range), `home` (holds the start pose; joints
only), `scripted` (hover, descend, close, carry: what the action space allows
before any learning, from privileged state; `tasks/plans.py`); or a
trained NPG checkpoint (its deterministic mean policy, on its own task, or with
--sample_log_std its samples at that log-std: what exploration noise costs it); or the
scripted plan a run's teacher chose (`--teacher_of`: its teacher.json, on the
run's task and action space). Each line ends with the episodes' outcomes: success,
or the first stage that failed (no_lift, dropped, missed_target, brief_at_target).
--report and --pose_plot also split each line's success by where the object started
(how far forward, and which way and how far the hand must turn to lay it across the
fingers).
--plan_override changes fields of the scripted plan (`--policy=scripted`, and
every `--teacher_of` plan): with the same --seed, the same episodes, so one change
to a teacher is measured against the plan it chose. --run_time_limit and
--contact_cone score a run at another horizon or with other friction cones.
"""

import dataclasses
import os

import numpy as np
from absl import app, flags

FLAGS = flags.FLAGS

import synergy_suite  # noqa: F401  picks MUJOCO_GL before dm_control loads
from synergy_suite import cli, evaluation, tasks
from synergy_suite.tasks import physics, relocate
from synergy_suite.fileio import atomic_write
from synergy_suite.agents.npg import acting, builder, config as config_lib
from synergy_suite.models import on_demand

_TASK = flags.DEFINE_string("task", "relocate_flashlight",
                            f"Task name, or 'all'. Known: {', '.join(tasks.ALL)}.")
_MESH_OBJECT = cli.define_mesh_flags()
_OBJECT_BUILD = cli.define_object_build_flags()
_POLICY = flags.DEFINE_enum("policy", "random", ["random", "zero", "home", "scripted"],
                            "Policy.")
_ACTION_SPACE = flags.DEFINE_enum(
    "action_space", None, list(tasks.ACTION_SPACES), "Action space of --task: default "
    f"train.py's, {config_lib.TrainConfig.action_space} (joints for --policy=home, and for "
    "a --mesh without a synergy space). A checkpoint brings its own.")
_SYNERGY_DIR = flags.DEFINE_string(
    "synergy_dir", None, "Synergy bundles for --action_space (a bundle, or a folder of "
    "<object>_z4 bundles; default: the shipped ones). A --mesh's default: the one train.py "
    "built in --objects_cache.")
_EPISODES = flags.DEFINE_integer("episodes", 100, "Episodes per task.", lower_bound=1)
_SEED = flags.DEFINE_integer("seed", 0, "Seed of the environment and the policy.")
_TIME_LIMIT = flags.DEFINE_integer("time_limit", 200, "Control steps per episode.")
_RUN_TIME_LIMIT = flags.DEFINE_integer(
    "run_time_limit", None, "Control steps per episode for --checkpoint and --teacher_of "
    "runs (default: each run's own), e.g. 1000 for the paper's horizon. A run that "
    "observes time keeps its clock: time_fraction reaches 1 where it did in training "
    "and stays there.", lower_bound=1)
_CONTACT_CONE = flags.DEFINE_enum(
    "contact_cone", None, list(relocate.CONTACT_CONES), "MuJoCo's friction cone of the "
    "scene (RelocateConfig.contact_cone): for --task, default pyramidal; for --checkpoint "
    "and --teacher_of runs, default the run's own, else scored in this one.")
_PHYSICS = flags.DEFINE_enum(
    "physics", None, list(physics.SCENES), "The physics scene (tasks/physics.py): for "
    f"--task, default {physics.DEFAULT_SCENE}; for --checkpoint and --teacher_of runs, "
    "default the run's own, else scored in this one.")
_VIDEO = flags.DEFINE_string("video", None, "Film the first --video_episodes episodes to "
                             "this mp4, each frame labelled with its episode's outcome, and "
                             "write a PNG strip of key frames beside it (offscreen: "
                             "MUJOCO_GL=egl, the default, or osmesa).")
_VIDEO_EPISODES = flags.DEFINE_integer("video_episodes", 3, "Episodes in the video.")
_VIDEO_FPS = flags.DEFINE_float(
    "video_fps", 25.0, "Frames per second of simulated time in the video (every k-th "
    "control step is filmed, and each episode's end); at most 100, one per control step.",
    lower_bound=1.0, upper_bound=100.0)
_CAMERA = flags.DEFINE_enum("camera", relocate.GRASP_CAMERA,
                            [relocate.GRASP_CAMERA, "fixed", "front", "side"],
                            "grasp: beside and ahead of the hand, aimed at the palm (sees "
                            "the fingers and the object); fixed: DAPG's, behind the forearm.")
_CHECKPOINT = flags.DEFINE_list("checkpoint", [], "NPG checkpoint.pkl files (or their "
                                "workdirs): evaluates each one's mean policy on its task.")
_PRETRAINED = flags.DEFINE_bool(
    "pretrained", False, "Evaluate the policy shipped for --task and --action_space (default "
    f"{config_lib.TrainConfig.action_space}) as its run was scored: at its final horizon, "
    "its plan re-grasping as then, on its final evaluation's episodes (so --episodes=100 "
    "gives its final.json figure).")
_TEACHER_OF = flags.DEFINE_list("teacher_of", [], "Training runs' workdirs: evaluates the "
                                "scripted plan each one's teacher chose (teacher.json; never "
                                "re-chosen), on the run's task and action space.")
_SAMPLE_LOG_STD = flags.DEFINE_float(
    "sample_log_std", None, "Checkpoints: sample their policy with this log-std per action "
    "(seeded by --seed), as training explores, instead of taking its mean.")
_REPORT = flags.DEFINE_string("report", None, "Also write every line's result to this "
                              "markdown file (rewritten atomically after each line): its "
                              "outcomes, then its success by the object's initial pose.")
_SCRIPTED_PLAN = flags.DEFINE_enum(
    "scripted_plan", "default", ["default", "grasp_aligned"], "--policy=scripted: the "
    "plan's geometry; grasp_aligned turns the hand to the object's yaw and sets it back "
    "as the grasp data did (RelocatePlan.grasp_aligned).")
_PLAN_OVERRIDE = flags.DEFINE_multi_string(
    "plan_override", [], "FIELD=VALUE (a Python literal) replacing a field of the scripted "
    "plan (tasks/plans.RelocatePlan) of --policy=scripted, of every "
    "--teacher_of run and of the plan every residual --checkpoint acts on, e.g. "
    "--plan_override=hover=0.05 --plan_override=retries=6 "
    "--plan_override='grasp_synergy=(-1, 1, -1, 1)'. Repeatable.")
_POSE_PLOT = flags.DEFINE_string("pose_plot", None, "Also plot every line's success by the "
                                 "object's initial pose (how far forward it starts, which "
                                 "way and how far the hand must turn to it) to this PNG.")


def _plan_overrides():
    """--plan_override as {field: value}; a bad one is a usage error."""
    from synergy_suite.experts import plan_overrides
    try:
        return plan_overrides.parse_plan_overrides(_PLAN_OVERRIDE.value)
    except ValueError as e:
        raise app.UsageError(str(e)) from e


def _plan_label(overrides) -> str:
    from synergy_suite.experts import plan_overrides
    return f"  plan {plan_overrides.describe_overrides(overrides)}" if overrides else ""


def _overridden(plan, overrides):
    """`plan` with `overrides`; a plan they break is a usage error."""
    from synergy_suite.experts import plan_overrides
    try:
        return plan_overrides.override_plan(plan, overrides)
    except ValueError as e:
        raise app.UsageError(f"the scripted plan with --plan_override: {e}") from e


def _expert(env, plan, overrides):
    """The scripted expert of `plan` with `overrides`; a plan they break, or one that
    does not fit the action space, is a usage error."""
    from synergy_suite.experts import plans
    plan = _overridden(plan, overrides)
    try:
        return plans.ScriptedRelocatePolicy(env, plan)
    except ValueError as e:
        raise app.UsageError(f"the scripted plan with --plan_override: {e}") from e


def _policy(name, env, seed):
    spec = env.action_spec()
    if name == "random":
        return evaluation.random_policy(spec, seed)
    if name == "zero":
        return evaluation.constant_policy(spec.generate_value())
    if name == "scripted":
        from synergy_suite.experts import plans
        plan = plans.RelocatePlan()
        if _SCRIPTED_PLAN.value == "grasp_aligned":
            plan = plans.RelocatePlan.grasp_aligned(plans.grasp_data_set_back(env, True))
        return _expert(env, plan, _plan_overrides())
    if env.task.action_space.name != "joints":
        raise app.UsageError("--policy=home needs --action_space=joints")
    env.reset()  # compiles the model, so the home controls are known
    task = env.task
    return evaluation.constant_policy(
        task.action_space.from_control(task.hand.home_control(env.physics)))


def _run_config(path):
    """(the run's TrainConfig, its checkpoint's state) of a checkpoint or its workdir."""
    from synergy_suite.agents.npg import training  # reads the pickle; no JAX needed

    if os.path.isdir(path):
        path = os.path.join(path, training.CHECKPOINT_NAME)
    if not os.path.exists(path):
        raise app.UsageError(f"--checkpoint/--teacher_of: {path} does not exist (give a "
                             f"{training.CHECKPOINT_NAME} file or the run's workdir)")
    try:
        state = training.load_checkpoint(path)
    except (FileNotFoundError, training.CheckpointError) as e:
        raise app.UsageError(str(e)) from e
    return training.config_from_dict(state["config"]), state


def _checkpoint_policy(state, sample_log_std=None, seed=0):
    """A checkpoint's deterministic mean policy, or its samples at `sample_log_std`."""
    snapshot = state["policy"]
    if sample_log_std is None:
        policy = acting.NumpyPolicy(snapshot)
        return lambda timestep: policy.mean(acting.flatten_observation(timestep.observation))
    policy = acting.NumpyPolicy(dict(
        snapshot, log_std=np.full_like(snapshot["log_std"], sample_log_std)))
    rng = np.random.default_rng(seed)
    return lambda timestep: policy.sample(acting.flatten_observation(timestep.observation),
                                          rng)


def _teacher_policy(workdir, config, env_factory, env):
    """The scripted expert of the plan a run's teacher chose, read from its workdir."""
    from synergy_suite.experts import search as teacher

    if config.teacher != "default" and not os.path.exists(
            os.path.join(workdir, teacher.FILE_NAME)):
        raise app.UsageError(f"{workdir} holds no {teacher.FILE_NAME}: its "
                             f"{config.teacher} teacher never chose a plan there")
    try:
        plan = teacher.make_plan(workdir, env, config.teacher, config.seed, progress=False)
    except teacher.TeacherError as e:
        raise app.UsageError(str(e)) from e
    return _expert(env, plan, _plan_overrides())


def _run_env_factory(run, config, workdir):
    """The environment recipe of a run; a residual one acts on the plan its teacher
    chose (never chosen again here: a missing or broken teacher.json is an error)."""
    from synergy_suite.experts import search as teacher
    if config.residual and config.teacher != "default" and not os.path.exists(
            os.path.join(workdir, teacher.FILE_NAME)):
        raise app.UsageError(f"{run} is a residual run, but {workdir} holds no "
                             f"{teacher.FILE_NAME}: the plan its policy corrects is lost")
    try:
        return builder.make_env_factory(config, workdir)
    except teacher.TeacherError as e:
        raise app.UsageError(str(e)) from e


def _video_path(label: str, many: bool):
    """--video, or with several evaluations one file per `label`."""
    video = _VIDEO.value
    if video and many:
        stem, ext = video.rsplit(".", 1) if "." in video else (video, "mp4")
        video = f"{stem}_{label}.{ext}"
    return video


def _with_time_limit(config, time_limit):
    """(the run's config at `time_limit` steps per episode, a label); None: as trained.
    The clock stays the run's, so its time_fraction observation is unchanged."""
    if time_limit is None or time_limit == config.time_limit:
        return config, ""
    clock = config.clock_steps or config.time_limit
    config = dataclasses.replace(config, time_limit=time_limit, clock_steps=clock)
    return config, f"  time_limit={time_limit} (clock {clock})"


def _with_contact_cone(config, cone):
    """(the run's config in a scene with `cone`, a label); None: as trained."""
    if cone is None or cone == config.contact_cone:
        return config, ""
    return dataclasses.replace(config, contact_cone=cone), f"  contact_cone={cone}"


def _with_physics(config, scene):
    """(the run's config in the physics `scene`, a label); None: as trained."""
    if scene is None or scene == config.physics:
        return config, ""
    return dataclasses.replace(config, physics=scene), f"  physics={scene}"


def _shipped_run():
    """The folder of the policy --pretrained names, with its final horizon and re-grasps
    as the defaults of --run_time_limit and --plan_override."""
    from synergy_suite.agents.npg import shipped
    if _CHECKPOINT.value or _TEACHER_OF.value or _MESH_OBJECT() is not None:
        raise app.UsageError("--pretrained evaluates a shipped policy of --task: without "
                             "--checkpoint, --teacher_of or --mesh")
    try:
        run = shipped.path_of(_TASK.value,
                               _ACTION_SPACE.value or config_lib.TrainConfig.action_space)
    except ValueError as e:
        raise app.UsageError(str(e)) from e
    config = _run_config(run)[0]
    if _RUN_TIME_LIMIT.value is None and config.final_time_limit:
        FLAGS.run_time_limit = config.final_time_limit
    if not _PLAN_OVERRIDE.value and config.residual and config.final_retries:
        FLAGS.plan_override = [f"retries={config.final_retries}"]
    FLAGS.checkpoint = [run]


def _evaluations():
    """(label, make) of every evaluation asked for; make() builds (task, a description
    of the policy, env, policy)."""
    jobs = []
    # Run by run (a policy beside its teacher), in the order given.
    runs = list(dict.fromkeys(_CHECKPOINT.value + _TEACHER_OF.value))
    for run in runs:
        for kind in [k for k, given in (("policy", _CHECKPOINT.value),
                                        ("teacher", _TEACHER_OF.value)) if run in given]:
            def make(run=run, kind=kind):
                config, state = _run_config(run)
                config, horizon = _with_time_limit(config, _RUN_TIME_LIMIT.value)
                config, cone = _with_contact_cone(config, _CONTACT_CONE.value)
                config, scene = _with_physics(config, _PHYSICS.value)
                horizon += cone + scene  # they say where the run is scored, not what it is
                workdir = run if os.path.isdir(run) else os.path.dirname(run)
                if kind == "teacher":  # the plan alone, also of a residual run
                    config = dataclasses.replace(config, residual=False)
                # The run's own task, action space and observations (e.g. observe_time);
                # a residual run's policy acts on its teacher's plan (teacher.json).
                env_factory = _run_env_factory(run, config, workdir)
                on_plan = kind == "policy" and config.residual and _PLAN_OVERRIDE.value
                if on_plan:  # the residual policy on the changed plan
                    env_factory = dataclasses.replace(env_factory, base_plan=_overridden(
                        env_factory.base_plan, _plan_overrides()))
                env = env_factory(seed=_SEED.value)
                if kind == "policy":
                    from synergy_suite.agents.npg import training
                    try:
                        training.check_bundle(state, env, run)
                    except training.CheckpointError as e:
                        raise app.UsageError(str(e)) from e
                    sampled = _SAMPLE_LOG_STD.value
                    label = "" if sampled is None else f"  sampled at log-std {sampled:g}"
                    label += _plan_label(_plan_overrides()) if on_plan else ""
                    return (config.task, f"policy={run}{label}{horizon}", env,
                            _checkpoint_policy(state, sampled, _SEED.value))
                return (config.task, f"teacher={config.teacher}  run={run}"
                        f"{_plan_label(_plan_overrides())}{horizon}", env,
                        _teacher_policy(workdir, config, env_factory, env))
            jobs.append((f"{kind}{len(jobs)}", make))
    if jobs:
        return jobs
    try:
        mesh = _MESH_OBJECT()
        synergy_dir = _SYNERGY_DIR.value
        if mesh is not None and not synergy_dir:
            built = on_demand.cached_bundle(mesh, *_OBJECT_BUILD())
            synergy_dir = None if built is None else str(built)
    except (ValueError, tasks.MeshError) as e:
        raise app.UsageError(str(e)) from e
    default_space = ("joints" if _POLICY.value == "home" or (
        mesh is not None and not synergy_dir) else config_lib.TrainConfig.action_space)
    space = _ACTION_SPACE.value or default_space
    if mesh is not None and space != "joints" and not synergy_dir:
        raise app.UsageError(
            f"--action_space={space}: {mesh.label} has no synergy space in "
            f"{_OBJECT_BUILD()[0]} yet; `python launch/train.py --mesh=...` builds it, or "
            "give --synergy_dir")
    names = [mesh] if mesh is not None else tasks.ALL if _TASK.value == "all" else [_TASK.value]
    for name in names:
        def make(name=name):
            try:
                env = tasks.load(name, seed=_SEED.value, time_limit=_TIME_LIMIT.value,
                                 action_space=space, synergy_dir=synergy_dir,
                                 contact_cone=_CONTACT_CONE.value or "pyramidal",
                                 physics=_PHYSICS.value or physics.DEFAULT_SCENE)
            except ValueError as e:  # unknown task, bad time limit, no bundle: no traceback
                raise app.UsageError(str(e)) from e
            description = f"policy={_POLICY.value}  action_space={space}"
            if not isinstance(name, str):
                description += f"  mesh={name.path}"
            if _CONTACT_CONE.value:
                description += f"  contact_cone={_CONTACT_CONE.value}"
            if _PHYSICS.value:
                description += f"  physics={_PHYSICS.value}"
            if _POLICY.value == "scripted":
                description += (f"  scripted_plan={_SCRIPTED_PLAN.value}"
                                f"{_plan_label(_plan_overrides())}")
            label = name if isinstance(name, str) else name.task_name
            return label, description, env, _policy(_POLICY.value, env, _SEED.value)
        jobs.append((name if isinstance(name, str) else name.task_name, make))
    return jobs


def main(argv):
    del argv
    if _PRETRAINED.value:  # as if its folder were given as --checkpoint
        _shipped_run()
    if _VIDEO_EPISODES.value < 1:
        raise app.UsageError(f"--video_episodes must be at least 1, got {_VIDEO_EPISODES.value}")
    if _SAMPLE_LOG_STD.value is not None and not _CHECKPOINT.value:
        raise app.UsageError("--sample_log_std samples a trained policy: give --checkpoint")
    if _SAMPLE_LOG_STD.value is not None and not np.isfinite(_SAMPLE_LOG_STD.value):
        raise app.UsageError(f"--sample_log_std must be finite, got {_SAMPLE_LOG_STD.value}")
    scripted = _POLICY.value == "scripted" and not (_CHECKPOINT.value or _TEACHER_OF.value)
    if _PLAN_OVERRIDE.value and not (scripted or _TEACHER_OF.value or _CHECKPOINT.value):
        raise app.UsageError("--plan_override changes a scripted plan: give "
                             "--policy=scripted, --teacher_of or a residual --checkpoint")
    if _PLAN_OVERRIDE.value and not (scripted or _TEACHER_OF.value):
        for run in _CHECKPOINT.value:  # refused before any evaluation, not after some
            if not _run_config(run)[0].residual:
                raise app.UsageError(
                    f"--plan_override changes a scripted plan, but {run} is not a "
                    "residual run (its policy acts alone) and no --teacher_of is given")
    if _SCRIPTED_PLAN.value != "default" and not scripted:
        raise app.UsageError("--scripted_plan chooses the geometry of --policy=scripted "
                             "(without --checkpoint or --teacher_of)")
    _plan_overrides()  # a bad override fails before any evaluation
    seeds = None
    if _PRETRAINED.value:  # the episodes its run's final evaluation scored, in order
        from synergy_suite.agents.npg import training
        seeds = training.final_seeds(_run_config(_CHECKPOINT.value[0])[0], _EPISODES.value)
    jobs, rows = _evaluations(), []
    for label, make in jobs:
        task, description, env, policy = make()
        video = _video_path(label, len(jobs) > 1)
        result = evaluation.evaluate(env, policy, _EPISODES.value, video_path=video,
                                     video_episodes=_VIDEO_EPISODES.value,
                                     video_fps=_VIDEO_FPS.value, camera=_CAMERA.value,
                                     episode_seeds=seeds)
        print(f"{task}  {description}  {result.summary()}", flush=True)
        if video:
            from synergy_suite import video as video_lib
            print(f"video: {video}, key frames: {video_lib.strip_path(video)}")
        rows.append((task, description, result))
        if _REPORT.value:
            atomic_write(_REPORT.value, (
                evaluation.report_table(rows) + "\nSuccess % (episodes) by the object's "
                "initial pose:\n\n" + evaluation.pose_table(rows)).encode())
        if _POSE_PLOT.value:
            evaluation.plot_success_by_pose(rows, _POSE_PLOT.value)


if __name__ == "__main__":
    cli.run(main)
