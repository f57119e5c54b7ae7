"""Demonstrations for a DAPG-style start: scripted relocations in the run's action space.

The paper trains NPG from scratch; DAPG (Rajeswaran et al. 2018) showed that a
few demonstrations, used for behaviour cloning and then as an extra term of the
policy gradient, cut the steps to success on relocate by an order of
magnitude. Here the demonstrator is `experts.plans` (privileged state,
no human data), acting through the same action space as the policy, so a
synergy policy imitates synergy actions. Actor side: no JAX.
"""

import dataclasses
import io
import os
import numpy as np
from tqdm import tqdm

from synergy_suite.agents.npg import acting
from synergy_suite.fileio import atomic_write

FILE_NAME = "demonstrations.npz"
_DEMO_SALT = 104_729  # separates demonstration seeds from training and evaluation seeds


class DemonstrationError(RuntimeError):
    """A demonstrations file that cannot be used for this run; it is left in place."""


@dataclasses.dataclass(frozen=True)
class Demonstrations:
    observations: np.ndarray  # (steps, obs_dim), flattened as the actors see them
    actions: np.ndarray  # (steps, action_dim), inside the action spec
    episode_successes: np.ndarray  # (episodes,) bool
    episode_returns: np.ndarray  # (episodes,)

    @property
    def episodes(self) -> int:
        return len(self.episode_successes)

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.episode_successes))


def collect(env, episodes: int, seed: int, progress: bool = True,
            plan=None) -> Demonstrations:
    """`episodes` episodes of the scripted `plan` (a RelocatePlan; default: its
    defaults) on `env` (a relocate task), seeded from `seed`."""
    from synergy_suite.experts import plans
    from synergy_suite.tasks import relocate
    if not isinstance(getattr(env, "task", None), relocate.Relocate):
        raise TypeError("demonstrations need a relocate task (the scripted policy reads "
                        f"its object and target); got {type(getattr(env, 'task', env))}")
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    spec = env.action_spec()
    expert = plans.ScriptedRelocatePolicy(env, plans.RelocatePlan() if plan is None else plan)
    observations, actions, successes, returns = [], [], [], []
    seeds = acting.episode_seeds(seed + _DEMO_SALT, 0, episodes)
    for episode_seed in tqdm(seeds, desc="demonstrations", unit="ep", disable=not progress):
        acting.seed_environment(env, episode_seed)
        timestep, total = env.reset(), 0.0
        while not timestep.last():
            observations.append(acting.flatten_observation(timestep.observation))
            action = np.clip(expert(timestep), spec.minimum, spec.maximum)
            actions.append(action)
            timestep = env.step(action)
            total += timestep.reward
        successes.append(env.task.episode_success)
        returns.append(total)
    return Demonstrations(np.array(observations), np.array(actions),
                          np.array(successes, bool), np.array(returns))


def save(path: str, demos: Demonstrations):
    buffer = io.BytesIO()
    np.savez(buffer, **dataclasses.asdict(demos))
    atomic_write(path, buffer.getvalue())


def load(path: str, obs_dim: int, action_dim: int) -> Demonstrations:
    """The demonstrations in `path`, or a DemonstrationError naming what is wrong."""
    try:
        with np.load(path, allow_pickle=False) as data:
            demos = Demonstrations(**{f.name: np.array(data[f.name])
                                      for f in dataclasses.fields(Demonstrations)
                                      # a required field that is absent raises below
                                      if f.name in data.files
                                      or f.default is dataclasses.MISSING})
    except FileNotFoundError:
        raise
    except Exception as e:
        raise DemonstrationError(f"{path} is not a readable demonstrations file "
                                 f"({type(e).__name__}: {e}); it was left as is") from e
    n = len(demos.observations)
    if (demos.observations.shape != (n, obs_dim) or demos.actions.shape != (n, action_dim)
            or not np.isfinite(demos.observations).all()
            or not np.isfinite(demos.actions).all()):
        raise DemonstrationError(
            f"{path} holds observations {demos.observations.shape} and actions "
            f"{demos.actions.shape}; this run needs (N, {obs_dim}) and (N, {action_dim}), "
            "finite")
    return demos


def load_or_collect(workdir: str, env, episodes: int, seed: int, obs_dim: int,
                    action_dim: int, progress: bool = True, plan=None) -> Demonstrations:
    """The run's demonstrations: read back from `workdir`, or collected and saved there."""
    path = os.path.join(workdir, FILE_NAME)
    if os.path.exists(path):
        demos = load(path, obs_dim, action_dim)
        if demos.episodes != episodes:
            raise DemonstrationError(f"{path} holds {demos.episodes} episodes, the run "
                                     f"asks for {episodes}; use another --workdir")
        return demos
    demos = collect(env, episodes, seed, progress, plan=plan)
    os.makedirs(workdir, exist_ok=True)
    save(path, demos)
    return demos
