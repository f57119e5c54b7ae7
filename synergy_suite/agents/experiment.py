"""The synergy-vs-standard experiment (the paper's Table 2 and Figure 5).

One NPG run per (object, action space, seed), each in its own workdir, so the
training loop's checkpoints make every run resumable and a finished run (its
`result.json`) is never repeated; one finished with fewer iterations than now asked
for continues from its last checkpoint. The final evaluation is the training loop's
last one: the deterministic (mean) policy on `eval_episodes` seeded episodes.
"""

import csv
import dataclasses
import io
import json
import os
import time
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from synergy_suite import fileio
from synergy_suite.agents.npg import config as config_lib, training
from synergy_suite.tasks import objects
from synergy_suite.tasks.mesh_object import MeshObject

# The paper's Table 2: success % (mean, std over 3 seeds), 5000 x 200 x 1000 steps.
PAPER_TABLE2 = {
    "apple": {"joints": (85.33, 6.03), "synergy": (93.66, 2.08)},
    "banana": {"joints": (80.67, 8.33), "synergy": (90.00, 4.73)},
    "hammer": {"joints": (92.33, 6.51), "synergy": (95.33, 4.13)},
    "lightbulb": {"joints": (21.67, 6.31), "synergy": (86.50, 5.51)},
    "flashlight": {"joints": (9.00, 1.73), "synergy": (88.16, 2.52)},
    "camera": {"joints": (15.00, 1.53), "synergy": (76.67, 4.62)},
}


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """Every (object, action space, seed) trained by one recipe (config.RECIPES). The
    budget fields left None are the recipe's; none of them is per object."""
    workdir: str = "runs/experiment"
    recipe: str = config_lib.DEFAULT_RECIPE
    # Built-in object names, or tasks.MeshObject descriptions of a user's meshes.
    objects: Sequence[Union[str, MeshObject]] = objects.NAMES
    action_spaces: Sequence[str] = (config_lib.TrainConfig.action_space, "joints")
    seeds: Sequence[int] = (0, 1, 2)
    num_actors: int = 2
    executor: str = "process"
    synergy_dir: str = ""
    # (label, bundle folder) of meshes whose synergy space was built on demand.
    object_bundles: Tuple[Tuple[str, str], ...] = ()
    physics: str = "fast"  # the physics scene of every run (RelocateConfig.physics)
    iterations: Optional[int] = None
    episodes_per_iteration: Optional[int] = None
    time_limit: Optional[int] = None
    eval_every: Optional[int] = None
    eval_episodes: Optional[int] = None
    final_time_limit: Optional[int] = None
    final_episodes: Optional[int] = None

    def __post_init__(self):
        for name in self.objects:  # every run's settings fail here, before any starts
            for space in self.action_spaces:
                self.run_config(name, space, self.seeds[0] if self.seeds else 0)

    def run_config(self, object_name, action_space: str, seed: int):
        mesh = None if isinstance(object_name, str) else object_name
        return config_lib.recipe_config(
            self.recipe, task=f"relocate_{object_name}" if mesh is None else mesh.task_name,
            mesh=mesh, action_space=action_space,
            synergy_dir=dict(self.object_bundles).get(label(object_name), self.synergy_dir),
            seed=seed, num_actors=self.num_actors,
            executor=self.executor, physics=self.physics, iterations=self.iterations,
            episodes_per_iteration=self.episodes_per_iteration, time_limit=self.time_limit,
            eval_every=self.eval_every, eval_episodes=self.eval_episodes,
            final_time_limit=self.final_time_limit, final_episodes=self.final_episodes)

    @property
    def example(self) -> config_lib.TrainConfig:
        """The settings every run shares (those of the first)."""
        return self.run_config(self.objects[0], self.action_spaces[0], self.seeds[0])

    @property
    def steps_per_run(self) -> int:
        """NPG env steps per policy (the teacher search and evaluations on top)."""
        c = self.example
        return c.iterations * c.episodes_per_iteration * c.time_limit

    def run_dir(self, object_name, action_space, seed) -> str:
        return os.path.join(self.workdir, f"{label(object_name)}_{action_space}_seed{seed}")

    def runs(self):
        return [(o, a, s) for o in self.objects for a in self.action_spaces for s in self.seeds]


def label(object_name) -> str:
    """A built-in object's name, or a MeshObject's label (run folders, table rows)."""
    return object_name if isinstance(object_name, str) else object_name.label


def result_path(run_dir: str) -> str:
    return os.path.join(run_dir, "result.json")


def run_one(config: ExperimentConfig, object_name, action_space, seed,
            progress: bool = True, stop_after=None) -> Dict:
    """Trains (or resumes) one run; returns its result (read back if already done)."""
    run_dir = config.run_dir(object_name, action_space, seed)
    run_config = config.run_config(object_name, action_space, seed)
    path = result_path(run_dir)
    if os.path.exists(path):
        with open(path) as f:
            result = json.load(f)
        # Results written before `iterations` was recorded: one progress row per iteration.
        done = int(result["iterations"]) if "iterations" in result else len(
            load_history(run_dir))
        if done == run_config.iterations:
            return result
        if done > run_config.iterations:
            raise ValueError(f"{run_dir} finished {done} iterations, more than the "
                             f"{run_config.iterations} asked for: use --iterations={done} "
                             "or another --workdir")
        # Finished with fewer iterations: continue it from its last checkpoint. The old
        # result stays until the new one replaces it, so an interruption loses nothing.
    start = time.time()
    loop = training.TrainingLoop(run_config, run_dir, progress=progress)
    try:
        history = loop.run(stop_after=stop_after)
        if loop.iteration < run_config.iterations:  # stopped early: no result yet
            return {}
        final = loop.final_evaluation()
    finally:
        loop.close()
    last = history[-1]
    scored = final or dict(success_rate=last["eval_success_rate"],
                           mean_return=last["eval_return"], time_limit=run_config.time_limit)
    result = dict(object=label(object_name), action_space=action_space, seed=seed,
                  iterations=loop.iteration, success_rate=scored["success_rate"],
                  eval_return=scored["mean_return"], scored_time_limit=scored["time_limit"],
                  plan_success_rate=scored.get("plan_success_rate"), kept=scored.get("kept"),
                  training_horizon_success_rate=last["eval_success_rate"],
                  env_steps=int(last["env_steps"]), wall_seconds_last_session=time.time() - start,
                  sampling_seconds=float(sum(r["time_sampling"] for r in history)))
    fileio.atomic_write(path, json.dumps(result, indent=1).encode())
    return result


def load_history(run_dir: str) -> List[Dict[str, float]]:
    with open(os.path.join(run_dir, "progress.csv")) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def paper_space(space: str, spaces: Sequence[str]) -> Optional[str]:
    """The paper's column beside `space`: its own, or, for the grip space, the paper's
    synergy space when that is not run beside it; None where the paper has none."""
    if space in ("joints", "synergy"):
        return space
    return "synergy" if space == "synergy_grip" and "synergy" not in spaces else None


def table2(config: ExperimentConfig, results: List[Dict]) -> str:
    """Markdown: success % mean +- std over seeds, ours beside the paper's."""
    c = config.example
    scored = (f"at {c.final_time_limit} steps"
              + (f" with up to {c.final_retries} re-grasps of the plan" if c.final_retries
                 else "") + f" on {c.final_episodes} episodes" if c.final_time_limit
              else f"at {c.time_limit} steps on {c.eval_episodes} episodes")
    lines = [f"Success % of the deterministic policy {scored}; recipe `{config.recipe}`: "
             f"{config.steps_per_run:,} NPG env steps per policy ({c.iterations} iterations "
             f"x {c.episodes_per_iteration} episodes x horizon {c.time_limit})"
             + (", a residual on the plan its teacher search chose (the search's env steps "
                "in each run's teacher.json, on top)" if c.residual else "")
             + (f", {c.demo_episodes} demonstrations" if c.demo_episodes else "")
             + f", {c.contact_cone} friction cones; seeds {list(config.seeds)}. Paper: from "
             "scratch, 5000 x 200 x 1000 (10^9 steps), 3 seeds.", ""]
    paper = {a: paper_space(a, config.action_spaces) for a in config.action_spaces}
    header = "| object | " + " | ".join(
        f"{a} (ours) | {paper[a]} (paper)" if paper[a] else f"{a} (ours)"
        for a in config.action_spaces) + " |"
    lines += [header, "|---" * (header.count("|") - 1) + "|"]
    means = {a: [] for a in config.action_spaces}
    for name in map(label, config.objects):
        cells = []
        for space in config.action_spaces:
            rates = [100 * r["success_rate"] for r in results
                     if r.get("object") == name and r.get("action_space") == space]
            if rates:
                means[space].append(np.mean(rates))
                cells.append(f"{np.mean(rates):.1f} ± {np.std(rates):.1f} (n={len(rates)})")
            else:
                cells.append("not run")
            if paper[space]:
                mean, std = PAPER_TABLE2.get(name, {}).get(paper[space], (None, None))
                cells.append("—" if mean is None else f"{mean:.2f} ± {std:.2f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    paper_mean = {s: np.mean([PAPER_TABLE2[o][s][0] for o in PAPER_TABLE2])
                  for s in ("joints", "synergy")}
    cells = []
    for space in config.action_spaces:
        cells.append(f"{np.mean(means[space]):.1f}" if means[space] else "—")
        if paper[space]:
            cells.append(f"{paper_mean[paper[space]]:.2f}")
    lines.append("| **mean** | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _read_json(path: str) -> Dict:
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


def teacher_table(config: ExperimentConfig) -> str:
    """Markdown, one row per run: the plan its teacher search chose, what the search cost,
    how well the plan alone and the final policy did, and which of them a residual run's
    choice kept (from its workdir files)."""
    def percent(value):
        return "—" if value is None else f"{100 * value:.0f}"

    lines = ["| object | action space | seed | teacher plan | grasp synergy | closing steps "
             "| search steps | plan alone % | policy % | kept |", "|---" * 10 + "|"]
    for name, space, seed in config.runs():
        run_dir = config.run_dir(name, space, seed)
        chosen = _read_json(os.path.join(run_dir, "teacher.json"))
        result = _read_json(result_path(run_dir))
        plan = chosen.get("plan", {})
        synergy = plan.get("grasp_synergy")
        closing = plan["carry_at"] - plan["close_at"] if plan else None
        lines.append(" | ".join([
            f"| {label(name)}", space, str(seed), plan.get("geometry", "—"),
            "—" if synergy is None else "(" + ", ".join(f"{v:g}" for v in synergy) + ")",
            "—" if closing is None else str(closing),
            f"{chosen['env_steps']:,}" if chosen else "0",
            percent(result.get("plan_success_rate")),
            percent(result.get("success_rate")), result.get("kept") or "—"]) + " |")
    return "\n".join(lines) + "\n"


def start_success_rate(run_dir: str):
    """The deterministic policy's success before NPG (iteration 0's evaluation
    episodes): the clone of a run with demonstrations, a residual run's teacher; None
    for a run from scratch."""
    demos = _read_json(os.path.join(run_dir, "demonstrations.json"))
    start = _read_json(os.path.join(run_dir, training.START_NAME))
    return demos.get("clone_eval_success_rate", start.get("start_eval_success_rate"))


def figure5(config: ExperimentConfig, path: str):
    """Per action space: mean +- std over objects and seeds of the sampled return and
    success, and of the deterministic evaluation's success, against env steps (from 0,
    the clone's or the teacher's, where every run has a start)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figure, (ax_return, ax_success, ax_eval) = plt.subplots(1, 3, figsize=(16, 4))
    for k, space in enumerate(config.action_spaces):
        curves, starts = [], []
        for name in config.objects:
            for seed in config.seeds:
                run_dir = config.run_dir(name, space, seed)
                if os.path.exists(os.path.join(run_dir, "progress.csv")):
                    curves.append(load_history(run_dir))
                    starts.append(start_success_rate(run_dir))
        if not curves:
            continue
        length = min(len(c) for c in curves)
        steps = np.array([r["env_steps"] for r in curves[0][:length]]) / 1e6
        returns = np.array([[r["mean_return"] for r in c[:length]] for c in curves])
        success = 100 * np.array([[r["success_rate"] for r in c[:length]] for c in curves])
        for axis, values in ((ax_return, returns), (ax_success, success)):
            mean, std = values.mean(axis=0), values.std(axis=0)
            axis.plot(steps, mean, color=f"C{k}", label=f"{space} ({len(curves)} runs)")
            axis.fill_between(steps, mean - std, mean + std, color=f"C{k}", alpha=0.2)
        # The deterministic policy, as Table 2 scores it, at each evaluation.
        evaluated = [[(r["env_steps"], r["eval_success_rate"]) for r in c[:length]
                      if np.isfinite(r["eval_success_rate"])] for c in curves]
        if all(s is not None for s in starts):  # where NPG started: the clone or teacher
            evaluated = [[(0.0, s)] + e for s, e in zip(starts, evaluated)]
        points = min(len(e) for e in evaluated)
        if points:
            values = 100 * np.array([[v for _, v in e[:points]] for e in evaluated])
            mean, std = values.mean(axis=0), values.std(axis=0)
            at = np.array([step for step, _ in evaluated[0][:points]]) / 1e6
            ax_eval.errorbar(at, mean, yerr=std, color=f"C{k}", marker="o", capsize=3,
                             label=f"{space} ({len(curves)} runs)")
    ax_return.set(xlabel="environment steps (millions)", ylabel="episode return (sampled)")
    ax_success.set(xlabel="environment steps (millions)", ylabel="success rate % (sampled)",
                   ylim=(-2, 102))
    ax_eval.set(xlabel="environment steps (millions)",
                ylabel="success rate % (deterministic evaluation)", ylim=(-2, 102))
    for axis in (ax_return, ax_success, ax_eval):
        axis.grid(alpha=0.3)
        if axis.get_legend_handles_labels()[0]:
            axis.legend()
    figure.suptitle(f"Figure 5 analogue: mean ± std over objects and seeds "
                    f"({config.steps_per_run:,} steps per policy)")
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=90)
    plt.close(figure)
    fileio.atomic_write(path, buffer.getvalue())


def frame_strip(config: ExperimentConfig, object_name: str, path: str, frames: int = 6,
                size: int = 200, seed: int = 0):
    """Rows: each action space's final policy; columns: frames of one episode."""
    from PIL import Image, ImageDraw
    from synergy_suite.agents.npg import acting, builder
    rows = []
    for space in config.action_spaces:
        run_dir = config.run_dir(object_name, space, config.seeds[0])
        state = training.load_checkpoint(os.path.join(run_dir, training.CHECKPOINT_NAME))
        policy = acting.NumpyPolicy(state["policy"])
        run_config = config.run_config(object_name, space, config.seeds[0])
        env = builder.make_env_factory(run_config, run_dir)(seed=seed)  # its observations, plan
        training.check_bundle(state, env, run_dir)
        horizon = run_config.time_limit
        timestep = env.reset()
        shots = set(np.linspace(0, horizon - 1, frames).astype(int).tolist())
        images = []
        for t in range(horizon):
            if t in shots:
                images.append(env.physics.render(size, size, camera_id="grasp"))
            timestep = env.step(policy.mean(acting.flatten_observation(timestep.observation)))
            if timestep.last():
                break
        while len(images) < frames:
            images.append(images[-1])
        row = Image.fromarray(np.concatenate(images, axis=1))
        ImageDraw.Draw(row).text((6, 6), f"{label(object_name)}: {space} policy",
                                 fill=(0, 0, 0))
        rows.append(np.asarray(row))
    with fileio.atomic_output(path) as tmp:
        Image.fromarray(np.concatenate(rows, axis=0)).save(tmp, format="PNG", optimize=True)
