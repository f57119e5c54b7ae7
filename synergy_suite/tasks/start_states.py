"""Episode start states: snapshots of a relocate episode that a later episode starts from.

A snapshot holds MuJoCo's integration state (time, joint positions and
velocities, actuator activations and controls, the solver's warm start, mocap
and applied forces: everything the next step reads) and the task's own
episode state that lives outside mjData (the target's position, whether the
object was lifted). Restored after a reset, it reproduces the recorded
physics bit for bit, so an episode started from it continues as the recorded
one would under the same actions.

Files hold the snapshots of whole trajectories (`save` / `load`), checked
against the task they are restored into: a file of another model's state size
is refused, as are empty, corrupt or non-finite ones.
"""

import dataclasses
import io
import json
import pathlib
from typing import List, Sequence

import mujoco
import numpy as np

from synergy_suite.fileio import atomic_write

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
FORMAT_VERSION = 1


class StartStateError(ValueError):
    """A start-state file that cannot be used; it names the file and the problem."""


@dataclasses.dataclass(frozen=True, eq=False)
class StartState:
    physics: np.ndarray  # (mj_stateSize(model, STATE_SPEC),) float64
    target: np.ndarray  # (3,) the target site's position
    lifted: bool

    def equals(self, other: "StartState") -> bool:
        """Bit for bit (NaN-free states: plain equality)."""
        return (np.array_equal(self.physics, other.physics)
                and np.array_equal(self.target, other.target) and self.lifted == other.lifted)


def state_size(physics) -> int:
    return int(mujoco.mj_stateSize(physics.model.ptr, STATE_SPEC))


def capture(env) -> StartState:
    """The state of `env` (a relocate environment) now."""
    physics, task = env.physics, env.task
    state = np.empty(state_size(physics), np.float64)
    mujoco.mj_getState(physics.model.ptr, physics.data.ptr, state, STATE_SPEC)
    return StartState(state, np.array(physics.bind(task.target_site).pos, np.float64),
                      bool(task.lifted))


def restore(physics, target_site, state: StartState) -> None:
    """Writes `state` into `physics` (the task restores its own episode fields)."""
    if state.physics.shape != (state_size(physics),):
        raise StartStateError(f"a start state of size {state.physics.shape} does not fit "
                              f"this model's {state_size(physics)}")
    physics.bind(target_site).pos = state.target
    mujoco.mj_setState(physics.model.ptr, physics.data.ptr, state.physics, STATE_SPEC)
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)


@dataclasses.dataclass(frozen=True)
class Trajectories:
    """Snapshots along recorded episodes: `states[i]` were taken every `every` steps."""
    states: List[List[StartState]]
    every: int
    info: dict

    def at(self, trajectory: int, fraction: float) -> StartState:
        """The snapshot `fraction` (0: the first, 1: the last) of the way along one."""
        states = self.states[trajectory]
        return states[min(int(round(fraction * (len(states) - 1))), len(states) - 1)]


def save(path, trajectories: Trajectories) -> None:
    if not trajectories.states or not all(trajectories.states):
        raise StartStateError(f"{path}: no snapshots to save (no successful trajectory)")
    flat = [s for states in trajectories.states for s in states]
    buffer = io.BytesIO()
    np.savez(buffer, physics=np.stack([s.physics for s in flat]),
             target=np.stack([s.target for s in flat]),
             lifted=np.array([s.lifted for s in flat], bool),
             lengths=np.array([len(t) for t in trajectories.states], np.int64),
             header=np.array(json.dumps(dict(format=FORMAT_VERSION, every=trajectories.every,
                                             info=trajectories.info))))
    atomic_write(pathlib.Path(path), buffer.getvalue())


def load(path, size: int) -> Trajectories:
    """The trajectories in `path` for a model of state size `size`; a StartStateError
    names the file and the problem (it is left as is)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.array(data[k]) for k in ("physics", "target", "lifted",
                                                     "lengths", "header")}
        header = json.loads(str(arrays["header"]))
        every, info = int(header["every"]), dict(header["info"])
        version = header["format"]
    except FileNotFoundError:
        raise
    except Exception as e:
        raise StartStateError(f"{path} is not a readable start-state file "
                              f"({type(e).__name__}: {e}); it was left as is") from e
    if version != FORMAT_VERSION:
        raise StartStateError(f"{path} has start-state format {version!r}; this release "
                              f"reads {FORMAT_VERSION}")
    physics, target, lifted, lengths = (arrays[k] for k in ("physics", "target", "lifted",
                                                             "lengths"))
    n = len(physics)
    if n == 0 or len(lengths) == 0 or (lengths < 1).any() or lengths.sum() != n:
        raise StartStateError(f"{path} holds no snapshots or inconsistent trajectory "
                              f"lengths ({n} snapshots, lengths {lengths.tolist()})")
    if physics.shape != (n, size) or target.shape != (n, 3) or lifted.shape != (n,):
        raise StartStateError(f"{path} holds states of shape {physics.shape}; this task's "
                              f"model needs (N, {size})")
    if not (np.isfinite(physics).all() and np.isfinite(target).all()):
        raise StartStateError(f"{path} holds non-finite states")
    flat = [StartState(p, t, bool(l)) for p, t, l in zip(physics, target, lifted)]
    bounds = np.concatenate([[0], np.cumsum(lengths)])
    states = [flat[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    return Trajectories(states, every, info)


def record(env, policy, seeds: Sequence[int], every: int, seed_environment,
           progress=None) -> Trajectories:
    """Snapshots every `every` steps along the episodes of `policy` (a callable on a
    TimeStep) with these seeds, kept for the episodes that succeeded."""
    if every < 1:
        raise ValueError(f"every must be at least 1, got {every}")
    spec, kept = env.action_spec(), []
    for seed in seeds:
        seed_environment(env, seed)
        timestep, states, step = env.reset(), [], 0
        while not timestep.last():
            if step % every == 0:
                states.append(capture(env))
            timestep = env.step(np.clip(policy(timestep), spec.minimum, spec.maximum))
            step += 1
        if env.task.episode_success:
            kept.append(states)
        if progress is not None:
            progress(len(kept))
    return Trajectories(kept, every, dict(episodes=len(seeds), successful=len(kept)))
