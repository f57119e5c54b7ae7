"""Trained policies that ship inside the package, one folder per (task, action space).

A shipped policy is a stripped workdir: its checkpoint holds the run's config and the
policy (no optimizer or value network: nothing to resume), beside the teacher.json of
the plan a residual policy acts on and the run's final.json. So `launch/eval.py
--pretrained` scores or films one with the same code that scores any run.
"""

import json
import os
import pathlib
import shutil
from typing import Dict, List

from synergy_suite.agents.npg import acting, builder, training
from synergy_suite.fileio import atomic_write

# The package's own; $SYNERGY_SUITE_POLICIES points --pretrained at another folder.
DIR = pathlib.Path(os.environ.get("SYNERGY_SUITE_POLICIES")
                   or pathlib.Path(__file__).parent / "pretrained")
_KEPT = ("teacher.json", training.FINAL_NAME, training.START_NAME, training.SELECTION_NAME)


def name_of(task: str, action_space: str) -> str:
    return f"{task}_{action_space}"


def available(root=DIR) -> List[str]:
    """The shipped policies' names, `<task>_<action space>`."""
    root = pathlib.Path(root)
    return sorted(p.name for p in root.iterdir()
                  if (p / training.CHECKPOINT_NAME).exists()) if root.is_dir() else []


def path_of(task: str, action_space: str, root=DIR) -> str:
    """The folder of the shipped policy, or a ValueError listing what ships."""
    folder = pathlib.Path(root) / name_of(task, action_space)
    if not (folder / training.CHECKPOINT_NAME).exists():
        shipped = ", ".join(available(root)) or "none"
        raise ValueError(f"no shipped policy for {task} in the {action_space} space; "
                         f"shipped: {shipped}")
    return str(folder)


CHECK_NAME = "check.json"


def scoring_env_factory(folder: str):
    """(checkpoint state, config, the environment recipe its run was scored in: the
    final horizon, the clock of training, the plan re-grasping as then) of a shipped
    policy or a run."""
    state = training.load_checkpoint(os.path.join(folder, training.CHECKPOINT_NAME))
    config = training.config_from_dict(state["config"])
    factory = builder.make_env_factory(config, folder)
    if config.final_time_limit:
        factory = training.final_env_factory(factory, config)
    return state, config, factory


def check(folder: str, episodes: int) -> Dict:
    """The first `episodes` of the run's final evaluation, replayed: per-episode success
    and return, with the versions they ran under."""
    from synergy_suite import evaluation, versions
    state, config, factory = scoring_env_factory(folder)
    policy = acting.NumpyPolicy(state["policy"])
    env = factory(seed=0)
    training.check_bundle(state, env, folder)
    result = evaluation.evaluate(
        env, lambda t: policy.mean(acting.flatten_observation(t.observation)),
        episodes, progress=False, episode_seeds=training.final_seeds(config, episodes))
    return dict(episodes=episodes, successes=[bool(v) for v in result.successes],
                returns=[float(v) for v in result.returns], versions=versions.report())


def export(workdir: str, root=DIR, check_episodes: int = 4) -> str:
    """Copies the finished run in `workdir` into `root` as a shipped policy, with the
    check its first `check_episodes` final-evaluation episodes give (check.json)."""
    state = training.load_checkpoint(os.path.join(workdir, training.CHECKPOINT_NAME))
    config = training.config_from_dict(state["config"])
    if config.mesh is not None:
        raise ValueError(f"{workdir} trained on a user's mesh ({config.mesh.path}): only "
                         "policies of built-in tasks ship")
    if config.final_time_limit and not os.path.exists(os.path.join(workdir,
                                                                   training.FINAL_NAME)):
        raise ValueError(f"{workdir} has no {training.FINAL_NAME}: finish the run first")
    if config.synergy_dir:
        state = with_package_bundles(state, workdir)
    folder = pathlib.Path(root) / name_of(config.task, config.action_space)
    folder.mkdir(parents=True, exist_ok=True)
    stripped = dict(state, learner={}, history=state["history"][-1:])
    training.save_checkpoint(str(folder / training.CHECKPOINT_NAME), stripped)
    for name in _KEPT:
        source = os.path.join(workdir, name)
        if os.path.exists(source):
            shutil.copyfile(source, folder / name)
    command = (f"python launch/train.py --task={config.task} "
               f"--action_space={config.action_space} --seed={config.seed}")
    atomic_write(str(folder / "source.json"), json.dumps(dict(
        trained_by=command, iteration=state["iteration"],
        note="the default recipe's run, if the config in checkpoint.pkl is that recipe's"),
        indent=1).encode())
    _write_check(folder, check_episodes)
    return str(folder)


def with_package_bundles(state: Dict, workdir: str) -> Dict:
    """`state` with its config decoding through the package's synergy bundles (a
    shipped policy cannot point at a folder of the machine it was trained on), or a
    ValueError where the package's bundle is not the one the policy was trained with."""
    packaged = dict(state, config=dict(state["config"], synergy_dir=""))
    env = builder.make_env_factory(training.config_from_dict(packaged["config"]),
                                   workdir)(seed=0)
    try:
        training.check_bundle(state, env, workdir)
    except training.CheckpointError as e:
        raise ValueError(
            f"{workdir} decodes through the synergy bundle in {state['config']['synergy_dir']}"
            f", which the package does not ship ({e}); ship that bundle first "
            "(launch/build_synergy.py --export_pretrained)") from e
    finally:
        env.close()
    return packaged


def recheck(name: str, root=DIR) -> Dict:
    """Replays a shipped policy's check anew and records it (check.json), for a change
    that moves the arithmetic of its rollouts on purpose; returns the new check."""
    folder = pathlib.Path(root) / name
    if not (folder / CHECK_NAME).exists():
        raise ValueError(f"no shipped policy {name!r} in {root}; shipped: "
                         f"{', '.join(available(root)) or 'none'}")
    with open(folder / CHECK_NAME) as f:
        episodes = json.load(f)["episodes"]
    return _write_check(folder, episodes)


def _write_check(folder, episodes: int) -> Dict:
    result = check(str(folder), episodes)
    atomic_write(str(pathlib.Path(folder) / CHECK_NAME), json.dumps(result, indent=1).encode())
    return result
