"""Demonstrations for a DAPG-style start: scripted relocations in the run's action space.

The paper trains NPG from scratch; DAPG (Rajeswaran et al. 2018) showed that a
few demonstrations, used for behaviour cloning and then as an extra term of the
policy gradient, cut the steps to success on relocate by an order of
magnitude. Here the demonstrator is `tasks.scripted_policy` (privileged state,
no human data), acting through the same action space as the policy, so a
synergy policy imitates synergy actions. Actor side: no JAX.
"""

import dataclasses
import io
import os
from typing import Sequence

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
    # (episodes,) env steps a lookahead teacher simulated to choose each episode's plan
    # (files from before the lookahead teacher lack it: zeros).
    simulated_steps: np.ndarray = None

    def __post_init__(self):
        if self.simulated_steps is None:
            object.__setattr__(self, "simulated_steps",
                               np.zeros(len(self.episode_successes), np.int64))

    @property
    def episodes(self) -> int:
        return len(self.episode_successes)

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.episode_successes))


def collect(env, episodes: int, seed: int, progress: bool = True, snapshot=None,
            round_index: int = 0, noisy: bool = False, plan=None,
            simulator=None) -> Demonstrations:
    """`episodes` scripted episodes on `env` (a relocate task), seeded from `seed`.

    With a policy `snapshot`, that policy acts (its mean, or with `noisy` a sample
    at its own log-std, as NPG will explore) and the scripted policy only labels
    each visited state with the action it would take (a DAgger round; the noise
    makes it DART-like). `round_index` gives each round its own episodes. `plan`
    is the scripted policy's RelocatePlan (default: its defaults), a YawBinnedPlan,
    or a PlanSequence chosen from per episode by simulating in `simulator`.
    """
    from synergy_suite.tasks import experts, relocate  # physics side only
    if not isinstance(getattr(env, "task", None), relocate.Relocate):
        raise TypeError("demonstrations need a relocate task (the scripted policy reads "
                        f"its object and target); got {type(getattr(env, 'task', env))}")
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    spec = env.action_spec()
    expert = experts.make_expert(env, plan, simulator)
    learner = None if snapshot is None else acting.NumpyPolicy(snapshot)
    observations, actions, successes, returns, simulated = [], [], [], [], []
    seeds = acting.episode_seeds(seed + _DEMO_SALT, round_index, episodes)
    desc = "demonstrations" if learner is None else f"DAgger round {round_index}"
    for episode_seed in tqdm(seeds, desc=desc, unit="ep", disable=not progress):
        acting.seed_environment(env, episode_seed)
        timestep, total = env.reset(), 0.0
        rng = np.random.default_rng(episode_seed + 1)
        while not timestep.last():
            observation = acting.flatten_observation(timestep.observation)
            label = np.clip(expert(timestep), spec.minimum, spec.maximum)
            observations.append(observation)
            actions.append(label)
            if learner is not None:
                action = learner.sample(observation, rng) if noisy else learner.mean(
                    observation)
                action = np.clip(action, spec.minimum, spec.maximum)
            else:
                action = label
            timestep = env.step(action)
            total += timestep.reward
        successes.append(env.task.episode_success)
        returns.append(total)
        prediction = getattr(expert, "prediction", None)
        simulated.append(0 if prediction is None else prediction.simulated_steps)
    return Demonstrations(np.array(observations), np.array(actions),
                          np.array(successes, bool), np.array(returns),
                          np.array(simulated, np.int64))


def concatenate(parts: Sequence[Demonstrations]) -> Demonstrations:
    return Demonstrations(*(np.concatenate([getattr(p, f.name) for p in parts])
                            for f in dataclasses.fields(Demonstrations)))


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
                    action_dim: int, progress: bool = True, plan=None,
                    simulator=None) -> Demonstrations:
    """The run's demonstrations: read back from `workdir`, or collected and saved there."""
    path = os.path.join(workdir, FILE_NAME)
    if os.path.exists(path):
        demos = load(path, obs_dim, action_dim)
        if demos.episodes != episodes:
            raise DemonstrationError(f"{path} holds {demos.episodes} episodes, the run "
                                     f"asks for {episodes}; use another --workdir")
        return demos
    demos = collect(env, episodes, seed, progress, plan=plan, simulator=simulator)
    os.makedirs(workdir, exist_ok=True)
    save(path, demos)
    return demos
