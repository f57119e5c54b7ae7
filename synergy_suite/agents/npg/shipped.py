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
from typing import List

from synergy_suite.agents.npg import training
from synergy_suite.fileio import atomic_write

# The package's own; $SYNERGY_SUITE_POLICIES points --pretrained at another folder.
DIR = pathlib.Path(os.environ.get("SYNERGY_SUITE_POLICIES")
                   or pathlib.Path(__file__).parent / "pretrained")
_KEPT = ("teacher.json", training.FINAL_NAME, training.START_NAME)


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


def export(workdir: str, root=DIR) -> str:
    """Copies the finished run in `workdir` into `root` as a shipped policy."""
    state = training.load_checkpoint(os.path.join(workdir, training.CHECKPOINT_NAME))
    config = training.config_from_dict(state["config"])
    if config.mesh is not None:
        raise ValueError(f"{workdir} trained on a user's mesh ({config.mesh.path}): only "
                         "policies of built-in tasks ship")
    if config.final_time_limit and not os.path.exists(os.path.join(workdir,
                                                                   training.FINAL_NAME)):
        raise ValueError(f"{workdir} has no {training.FINAL_NAME}: finish the run first")
    folder = pathlib.Path(root) / name_of(config.task, config.action_space)
    folder.mkdir(parents=True, exist_ok=True)
    stripped = dict(state, learner={}, history=state["history"][-1:])
    training.save_checkpoint(str(folder / training.CHECKPOINT_NAME), stripped)
    for name in _KEPT:
        source = os.path.join(workdir, name)
        if os.path.exists(source):
            shutil.copyfile(source, folder / name)
    atomic_write(str(folder / "source.json"), json.dumps(dict(
        workdir=os.path.abspath(workdir), iteration=state["iteration"]), indent=1).encode())
    return str(folder)
