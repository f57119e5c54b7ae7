"""A start-state curriculum for NPG, in the spirit of DemoStart and reverse curricula.

The teacher (a scripted plan) is used for exploring only: its successful episodes on
the run's own tuning seeds are recorded as MuJoCo snapshots (tasks/start_states.py),
never its actions. Training episodes start from those snapshots, late along the
trajectories first (the object already near the target), and the starts move
earlier each time the policy's success from the current ones reaches a threshold,
until every episode starts at the task's own initial state. The policy scored at
the end acts alone, from the task's own initial states.

Stage k of K samples each episode's start uniformly between fractions 1 - (k+1)/K
and 1 - k/K of a random recorded trajectory; the last stage (fraction 0) is the
task's own initial state. Every draw derives from (run seed, iteration), and the
stage is checkpointed with the run, so a resumed run continues the same schedule.
"""

import dataclasses
import os
from typing import List, Optional

import numpy as np
from tqdm import tqdm

from synergy_suite.agents.npg import acting
from synergy_suite.tasks import start_states

FILE_NAME = "start_states.npz"
_SALT = 15_485_863  # the recorded episodes' seeds: neither training's nor evaluation's


@dataclasses.dataclass(frozen=True)
class Schedule:
    stages: int  # K >= 2: K - 1 stages of snapshot starts, then the task's own
    threshold: float  # success from the current starts that moves them earlier

    def __post_init__(self):
        if self.stages < 2:
            raise ValueError(f"a curriculum needs at least 2 stages, got {self.stages}")
        if not 0 < self.threshold <= 1:
            raise ValueError(f"the curriculum threshold must be in (0, 1], got "
                             f"{self.threshold}")

    @property
    def last(self) -> int:
        return self.stages - 1

    def window(self, stage: int):
        """(earliest, latest) fraction along the trajectories of stage `stage`."""
        return 1.0 - (stage + 1) / self.stages, 1.0 - stage / self.stages

    def next_stage(self, stage: int, success_rate: float) -> int:
        """The stage after an iteration with this success from stage `stage`'s starts."""
        return stage + 1 if stage < self.last and success_rate >= self.threshold else stage


def episode_starts(trajectories: start_states.Trajectories, schedule: Schedule, stage: int,
                   run_seed: int, iteration: int,
                   count: int) -> List[Optional[start_states.StartState]]:
    """The start state of each of an iteration's `count` episodes (None: its own)."""
    if stage >= schedule.last:
        return [None] * count
    rng = np.random.default_rng([run_seed, iteration, _SALT])
    low, high = schedule.window(stage)
    picks = rng.integers(len(trajectories.states), size=count)
    fractions = rng.uniform(low, high, size=count)
    return [trajectories.at(int(i), float(f)) for i, f in zip(picks, fractions)]


def record_seeds(run_seed: int, episodes: int) -> List[int]:
    return acting.episode_seeds(run_seed + _SALT, 0, episodes)


def load_or_record(workdir: str, env, plan, episodes: int, run_seed: int, every: int,
                   progress: bool = True) -> start_states.Trajectories:
    """The run's recorded teacher trajectories: read back from `workdir`, or recorded
    now (the scripted `plan` on `episodes` tuning seeds) and saved there. Raises
    StartStateError where the file cannot be used or the teacher never succeeded."""
    from synergy_suite.experts import plans
    path = os.path.join(workdir, FILE_NAME)
    size = start_states.state_size(env.physics)
    if os.path.exists(path):
        trajectories = start_states.load(path, size)
        if trajectories.info.get("episodes") != episodes or trajectories.every != every:
            raise start_states.StartStateError(
                f"{path} was recorded from {trajectories.info.get('episodes')} episodes "
                f"every {trajectories.every} steps; this run asks for {episodes} every "
                f"{every}: use another --workdir")
        return trajectories
    policy = plans.ScriptedRelocatePolicy(env, plan)
    with tqdm(total=episodes, desc="curriculum: the teacher's episodes", unit="ep",
              disable=not progress) as bar:
        def tick(successful):
            bar.update(1)
            bar.set_postfix(successful=successful)
        trajectories = start_states.record(env, policy, record_seeds(run_seed, episodes),
                                           every, acting.seed_environment, tick)
    if not trajectories.states:
        raise start_states.StartStateError(
            f"the teacher relocated the object in none of {episodes} episodes: no start "
            "states to begin from (try more --curriculum_episodes or another teacher)")
    os.makedirs(workdir, exist_ok=True)
    start_states.save(path, trajectories)
    return trajectories
