"""Viewer-free evaluation: success rate and return of a policy, optional video.

A policy is any callable from a dm_env TimeStep to an action. The task, not
the policy, decides success (`Relocate.episode_success`), so every agent and
baseline is judged by the same rule.
"""

import dataclasses
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import dm_env
import numpy as np
from tqdm import tqdm

from synergy_suite.fileio import atomic_output

Policy = Callable[[dm_env.TimeStep], np.ndarray]


@dataclasses.dataclass(frozen=True)
class EvalResult:
    returns: np.ndarray  # one per episode
    successes: np.ndarray  # bool, one per episode
    goal_steps: np.ndarray  # steps per episode within success_distance of the target
    outcomes: np.ndarray  # str, one per episode: the task's episode_outcome (relocate.OUTCOMES)

    def outcome_counts(self) -> Dict[str, int]:
        """Episodes per outcome, every outcome of relocate.OUTCOMES listed."""
        from synergy_suite.tasks import relocate
        return {o: int(np.sum(self.outcomes == o)) for o in relocate.OUTCOMES}

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.successes))

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns))

    def summary(self) -> str:
        return (f"episodes {len(self.returns)}  success {100 * self.success_rate:.1f} %  "
                f"return {self.mean_return:.2f} +- {np.std(self.returns):.2f}  "
                f"goal steps {np.mean(self.goal_steps):.1f}  outcomes "
                + " ".join(f"{o} {n}" for o, n in self.outcome_counts().items()))


def random_policy(action_spec, seed=None) -> Policy:
    """Uniform random actions inside the spec's bounds (seeded)."""
    rng = np.random.default_rng(seed)
    low, high = np.broadcast_to(action_spec.minimum, action_spec.shape), np.broadcast_to(
        action_spec.maximum, action_spec.shape)
    return lambda timestep: rng.uniform(low, high)


def constant_policy(action) -> Policy:
    action = np.array(action, dtype=np.float64)
    return lambda timestep: action


def evaluate(env, policy: Policy, episodes: int, video_path: Optional[str] = None,
             video_episodes: int = 1, camera: str = "fixed", width: int = 640,
             height: int = 480, progress: bool = True) -> EvalResult:
    """Runs `episodes` episodes; renders the first `video_episodes` to an mp4."""
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    returns, successes, goal_steps, outcomes = [], [], [], []
    frames: List[np.ndarray] = []
    bar = tqdm(range(episodes), desc="evaluate", unit="ep", disable=not progress)
    for episode in bar:
        record = video_path is not None and episode < video_episodes
        timestep = env.reset()
        total = 0.0
        while True:
            if record:
                frames.append(env.physics.render(height, width, camera_id=camera))
            timestep = env.step(policy(timestep))
            total += timestep.reward
            if timestep.last():
                break
        returns.append(total)
        successes.append(env.task.episode_success)
        goal_steps.append(env.task.goal_steps)
        outcomes.append(env.task.episode_outcome(env.physics))
        bar.set_postfix(success=f"{100 * np.mean(successes):.0f}%",
                        ret=f"{np.mean(returns):.1f}")
    if video_path is not None:
        write_video(video_path, frames, fps=round(1.0 / env.control_timestep()))
    return EvalResult(np.array(returns), np.array(successes, bool), np.array(goal_steps),
                      np.array(outcomes, dtype=str))


def report_table(rows: Sequence[Tuple[str, str, EvalResult]]) -> str:
    """A markdown table of (task, policy description, result) rows: success, return
    and the episodes of each outcome."""
    from synergy_suite.tasks import relocate
    lines = ["| task | policy | episodes | success % | return | "
             + " | ".join(relocate.OUTCOMES[1:]) + " |",
             "|---|---|---|---|---|" + "---|" * (len(relocate.OUTCOMES) - 1)]
    for task, description, result in rows:
        counts = result.outcome_counts()
        lines.append(f"| {task} | {description} | {len(result.returns)} | "
                     f"{100 * result.success_rate:.0f} | {result.mean_return:.1f} | "
                     + " | ".join(str(counts[o]) for o in relocate.OUTCOMES[1:]) + " |")
    return "\n".join(lines) + "\n"


def write_video(path: str, frames, fps: int):
    """An mp4, written atomically: no half-written files."""
    import imageio.v2 as imageio

    if not frames:
        raise ValueError("no frames to write")
    with atomic_output(path) as tmp:
        with imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                macro_block_size=8) as writer:
            for frame in frames:
                writer.append_data(frame)
