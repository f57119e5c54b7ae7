"""Viewer-free evaluation: success rate and return of a policy, optional video.

A policy is any callable from a dm_env TimeStep to an action. The task, not
the policy, decides success (`Relocate.episode_success`), so every agent and
baseline is judged by the same rule.
"""

import dataclasses
import re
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
    # (episodes, 3): the object's x, y (m) and yaw (rad) after each reset: where it
    # started, to tell which poses a policy fails at (success_by_pose).
    initial_poses: np.ndarray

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
             video_episodes: int = 3, camera: str = "grasp", width: int = 640,
             height: int = 480, video_fps: float = 25.0, progress: bool = True,
             episode_seeds: Optional[Sequence[int]] = None) -> EvalResult:
    """Runs `episodes` episodes, each from the environment's own random state or, with
    `episode_seeds`, seeded by its own (the episodes a training run scored). With
    `video_path`, films the first `video_episodes` from `camera` (default: the task's
    grasp camera), each frame labelled with its episode's outcome, and writes a PNG
    strip of key frames beside the mp4. It films every k-th control step for about
    `video_fps` frames per second of simulated time, and each episode's last state:
    a frame per 10 ms step would render four times as much for a video no one can
    tell apart, and hold a 1000-step episode's 0.9 GB of frames in memory."""
    from synergy_suite import video
    from synergy_suite.tasks import seeding
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    if episode_seeds is not None and len(episode_seeds) < episodes:
        raise ValueError(f"{episodes} episodes need as many seeds, got {len(episode_seeds)}")
    if video_path is not None and video_episodes < 1:
        raise ValueError(f"video_episodes must be at least 1, got {video_episodes}")
    control_rate = 1.0 / env.control_timestep()
    if video_path is not None and not 0 < video_fps <= control_rate:
        raise ValueError(f"video_fps must be in (0, {control_rate:g}] (one frame per "
                         f"control step at most), got {video_fps}")
    stride = max(1, round(control_rate / video_fps))
    returns, successes, goal_steps, outcomes, initial_poses = [], [], [], [], []
    filmed: List[List[np.ndarray]] = []
    filmed_count = min(video_episodes, episodes) if video_path is not None else 0
    bar = tqdm(range(episodes), desc="evaluate", unit="ep", disable=not progress)
    for episode in bar:
        record = episode < filmed_count
        if episode_seeds is not None:
            seeding.seed_environment(env, episode_seeds[episode])
        timestep = env.reset()
        initial_poses.append(_planar_pose(env))
        total, frames, at_target, filmed_steps = 0.0, [], [], []

        def film():
            frames.append(env.physics.render(height, width, camera_id=camera))
            at_target.append(env.task.goal_steps)
            filmed_steps.append(env.task.steps)

        while True:
            if record and env.task.steps % stride == 0:
                film()
            timestep = env.step(policy(timestep))
            total += timestep.reward
            if timestep.last():
                if record:
                    film()  # the episode's end, whatever the stride
                break
        returns.append(total)
        successes.append(env.task.episode_success)
        goal_steps.append(env.task.goal_steps)
        outcomes.append(env.task.episode_outcome(env.physics))
        if record:
            filmed.append(video.annotate(frames, episode, filmed_count, outcomes[-1],
                                         at_target, env.task.config.success_steps + 1,
                                         steps=filmed_steps))
        bar.set_postfix(success=f"{100 * np.mean(successes):.0f}%",
                        ret=f"{np.mean(returns):.1f}")
    if video_path is not None:
        video.write_video(video_path, [f for frames in filmed for f in frames],
                          fps=control_rate / stride)
        video.write_strip(video.strip_path(video_path), filmed)
    return EvalResult(np.array(returns), np.array(successes, bool), np.array(goal_steps),
                      np.array(outcomes, dtype=str), np.array(initial_poses).reshape(-1, 3))


def _planar_pose(env) -> Tuple[float, float, float]:
    """(x, y, yaw) of the task's object, as the episode starts."""
    from synergy_suite.tasks import kinematics
    position, quaternion = env.task.prop.get_pose(env.physics)
    return float(position[0]), float(position[1]), kinematics.object_yaw(quaternion)


@dataclasses.dataclass(frozen=True)
class PoseBins:
    """How success_by_pose splits the episodes: by how far forward the object starts
    (y, m; the arm stands at -y; DAPG's range is [-0.15, 0.3]) and by the turn the hand
    must make to lay the object across its fingers (degrees in [-90, 90), positive
    counter-clockwise seen from above). Signed, because the hand's reach is not: its
    wrist deviates 30 degrees one way and 10 the other."""
    forward_edges: Tuple[float, ...] = (-0.15, 0.0, 0.15, 0.3)
    turn_edges: Tuple[float, ...] = (-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0)

    def __post_init__(self):
        for name, edges in (("forward_edges", self.forward_edges),
                            ("turn_edges", self.turn_edges)):
            if len(edges) < 2 or any(b <= a for a, b in zip(edges, edges[1:])):
                raise ValueError(f"{name} must be at least 2 increasing values, got {edges}")


def hand_turn_degrees(yaw) -> np.ndarray:
    """The turn (degrees, in [-90, 90), positive counter-clockwise seen from above)
    the hand must make from home to lay an object of this yaw across its fingers."""
    from synergy_suite.tasks import kinematics
    return np.degrees(kinematics.fold_yaw(yaw))


def success_by_pose(result: EvalResult, bins: PoseBins = PoseBins()
                    ) -> Dict[str, List[Tuple[str, int, int]]]:
    """{'forward': ..., 'turn': ...}: per bin (label, episodes, successes). The last
    bin of each closes at its upper edge; poses outside the edges count nowhere."""
    factors = {
        "forward": (result.initial_poses[:, 1], bins.forward_edges, "y {:+.2f}..{:+.2f} m"),
        "turn": (hand_turn_degrees(result.initial_poses[:, 2]), bins.turn_edges,
                 "turn {:g}..{:g} deg")}
    table = {}
    for factor, (values, edges, label) in factors.items():
        rows = []
        for k, (low, high) in enumerate(zip(edges, edges[1:])):
            last = k == len(edges) - 2
            inside = (values >= low) & ((values <= high) if last else (values < high))
            rows.append((label.format(low, high), int(inside.sum()),
                         int(result.successes[inside].sum())))
        table[factor] = rows
    return table


def pose_table(rows: Sequence[Tuple[str, str, EvalResult]],
               bins: PoseBins = PoseBins()) -> str:
    """A markdown table of success % (episodes) per pose bin, one row per
    (task, policy description, result)."""
    if not rows:
        raise ValueError("no results to tabulate")
    header = [label for factor in success_by_pose(rows[0][2], bins).values()
              for label, _, _ in factor]
    lines = ["| task | policy | " + " | ".join(header) + " |",
             "|---|---|" + "---|" * len(header)]
    for task, description, result in rows:
        cells = [f"{100 * s / n:.0f} ({n})" if n else "- (0)"
                 for factor in success_by_pose(result, bins).values() for _, n, s in factor]
        lines.append(f"| {task} | {description} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def line_colors(count: int) -> np.ndarray:
    """`count` distinct RGBA colours, one per plotted line: matplotlib's default cycle
    repeats after 10, so a policy beside its teacher for six objects (12 lines) would
    share colours. tab20 pairs a dark and a light shade, as such pairs come."""
    from matplotlib import colormaps
    if count <= 10:
        return colormaps["tab10"](np.arange(count))
    if count <= 20:
        return colormaps["tab20"](np.arange(count))
    return colormaps["turbo"](np.linspace(0.0, 1.0, count))


def plot_success_by_pose(rows: Sequence[Tuple[str, str, EvalResult]], path: str,
                         bins: PoseBins = PoseBins()):
    """A PNG, written atomically: success % per pose bin, one bar per row, the
    forward distance on the left, the hand's turn on the right."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        raise ValueError("no results to plot")
    height = 4.5 + 0.2 * len(rows)  # inches: the bars, then one legend line per row
    figure, axes = plt.subplots(1, 2, figsize=(12, height), sharey=True)
    width = 0.8 / len(rows)
    colors = line_colors(len(rows))
    for axis, factor, title, unit in zip(axes, ("forward", "turn"), (
            "by how far forward the object starts", "by the hand's turn to it"), (
            "y (m; the arm stands at -y)", "turn (degrees; + counter-clockwise from above)")):
        for j, (task, description, result) in enumerate(rows):
            per_bin = success_by_pose(result, bins)[factor]
            rates = [100 * s / n if n else 0.0 for _, n, s in per_bin]
            # Paths shortened to their last part: run folders tell the lines apart.
            axis.bar(np.arange(len(per_bin)) + (j - (len(rows) - 1) / 2) * width, rates,
                     width, color=colors[j], label=re.sub(r"=\S*/", "=", f"{task}  {description}"))
        # The bin's range only ("-90..-60"): the axis label names the factor and unit.
        axis.set_xticks(np.arange(len(per_bin)),
                        [label.split()[1] for label, _, _ in per_bin])
        axis.set_xlabel(unit)
        axis.set_title(f"success {title}")
        axis.set_ylim(0, 100)
    axes[0].set_ylabel("success %")
    # One line per row: two columns of run paths ran off the figure's edges.
    figure.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=1,
                  fontsize=8, frameon=False)
    figure.tight_layout(rect=(0, (0.17 * len(rows) + 0.15) / height, 1, 1))
    with atomic_output(path) as tmp:
        figure.savefig(tmp, dpi=100, format="png")
    plt.close(figure)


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
