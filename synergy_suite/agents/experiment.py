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
from typing import Dict, List, Sequence, Tuple

import numpy as np

from synergy_suite import fileio
from synergy_suite.agents.npg import config as config_lib, teacher as teacher_lib, training
from synergy_suite.tasks import objects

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
    workdir: str = "runs/experiment"
    objects: Sequence[str] = objects.NAMES
    action_spaces: Sequence[str] = ("synergy", "joints")
    seeds: Sequence[int] = (0,)
    iterations: int = 50
    episodes_per_iteration: int = 40
    time_limit: int = 200
    eval_every: int = 10
    eval_episodes: int = 100
    num_actors: int = 2
    executor: str = "process"
    synergy_dir: str = ""
    demo_episodes: int = 0  # > 0: DAPG-style start from scripted demonstrations
    init_log_std: float = config_lib.NPGConfig.init_log_std
    min_log_std: float = config_lib.NPGConfig.min_log_std
    dagger_rounds: int = 0  # DAgger rounds after the cloning (needs demo_episodes)
    observe_time: bool = False  # the time_fraction observation (off in the paper)
    clock_steps: int = 0  # the steps time_fraction counts over; 0: time_limit
    contact_cone: str = "pyramidal"  # MuJoCo's friction cone of every run's scene
    physics: str = "fast"  # the physics scene of every run (RelocateConfig.physics)
    teacher: str = "default"  # the scripted plan of demonstrations and DAgger labels
    policy_hidden: Tuple[int, ...] = config_lib.NPGConfig.policy_hidden  # the paper's 64, 64
    bc_epochs: int = config_lib.NPGConfig.bc_epochs  # of each cloning fit (DAPG: 5)
    residual: bool = False  # the policy corrects its teacher's plan (TrainConfig.residual)

    def __post_init__(self):
        self.npg_config()  # bad NPG settings fail here, before any run starts
        if self.residual and (self.demo_episodes or self.teacher == "lookahead"):
            raise ValueError("a residual policy starts as its teacher: it takes no "
                             "demonstrations (--demo_episodes=0) and a teacher that follows "
                             "one plan through an episode (not lookahead)")
        if self.clock_steps < 0:
            raise ValueError(f"clock_steps must be >= 0 (0: time_limit), got {self.clock_steps}")
        from synergy_suite.tasks import physics, relocate  # physics side, only for names
        relocate.check_contact_cone(self.contact_cone)
        physics.get(self.physics)

    def npg_config(self) -> config_lib.NPGConfig:
        return config_lib.NPGConfig(init_log_std=self.init_log_std,
                                    min_log_std=self.min_log_std,
                                    policy_hidden=tuple(self.policy_hidden),
                                    bc_epochs=self.bc_epochs)

    @property
    def steps_per_run(self) -> int:
        return self.iterations * self.episodes_per_iteration * self.time_limit

    @property
    def imitation_steps_per_run(self) -> int:
        """Env steps spent before NPG: demonstrations and DAgger rounds."""
        if not self.demo_episodes:
            return 0
        episodes = self.demo_episodes + self.dagger_rounds * config_lib.TrainConfig.dagger_episodes
        return episodes * self.time_limit

    def run_config(self, object_name: str, action_space: str, seed: int):
        return config_lib.TrainConfig(
            task=f"relocate_{object_name}", action_space=action_space,
            synergy_dir=self.synergy_dir, seed=seed, iterations=self.iterations,
            episodes_per_iteration=self.episodes_per_iteration, time_limit=self.time_limit,
            num_actors=self.num_actors, executor=self.executor, eval_every=self.eval_every,
            eval_episodes=self.eval_episodes, demo_episodes=self.demo_episodes,
            dagger_rounds=self.dagger_rounds, observe_time=self.observe_time,
            clock_steps=self.clock_steps, contact_cone=self.contact_cone,
            physics=self.physics, teacher=self.teacher, residual=self.residual, npg=self.npg_config())

    def run_dir(self, object_name, action_space, seed) -> str:
        return os.path.join(self.workdir, f"{object_name}_{action_space}_seed{seed}")

    def runs(self):
        return [(o, a, s) for o in self.objects for a in self.action_spaces for s in self.seeds]


def result_path(run_dir: str) -> str:
    return os.path.join(run_dir, "result.json")


def run_one(config: ExperimentConfig, object_name, action_space, seed,
            progress: bool = True, stop_after=None) -> Dict:
    """Trains (or resumes) one run; returns its result (read back if already done)."""
    run_dir = config.run_dir(object_name, action_space, seed)
    path = result_path(run_dir)
    if os.path.exists(path):
        with open(path) as f:
            result = json.load(f)
        # Results written before `iterations` was recorded: one progress row per iteration.
        done = int(result["iterations"]) if "iterations" in result else len(
            load_history(run_dir))
        if done == config.iterations:
            return result
        if done > config.iterations:
            raise ValueError(f"{run_dir} finished {done} iterations, more than the "
                             f"{config.iterations} asked for: use --iterations={done} or "
                             "another --workdir")
        # Finished with fewer iterations: continue it from its last checkpoint. The old
        # result stays until the new one replaces it, so an interruption loses nothing.
    start = time.time()
    loop = training.TrainingLoop(config.run_config(object_name, action_space, seed), run_dir,
                                 progress=progress)
    try:
        history = loop.run(stop_after=stop_after)
    finally:
        loop.close()
    if loop.iteration < config.iterations:  # stopped early: no result yet
        return {}
    last = history[-1]
    result = dict(object=object_name, action_space=action_space, seed=seed,
                  iterations=loop.iteration, success_rate=last["eval_success_rate"],
                  eval_return=last["eval_return"],
                  env_steps=int(last["env_steps"]), wall_seconds_last_session=time.time() - start,
                  sampling_seconds=float(sum(r["time_sampling"] for r in history)))
    fileio.atomic_write(path, json.dumps(result, indent=1).encode())
    return result


def load_history(run_dir: str) -> List[Dict[str, float]]:
    with open(os.path.join(run_dir, "progress.csv")) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def table2(config: ExperimentConfig, results: List[Dict]) -> str:
    """Markdown: success % mean +- std over seeds, ours beside the paper's."""
    lines = [f"Success % of the deterministic policy on {config.eval_episodes} episodes; "
             f"budget {config.steps_per_run:,} env steps per policy ({config.iterations} "
             f"iterations x {config.episodes_per_iteration} episodes x horizon "
             f"{config.time_limit}); seeds {list(config.seeds)}"
             + (f"; MuJoCo's {config.contact_cone} friction cones"
                if config.contact_cone != "pyramidal" else "")
             + (f"; each run starts from {config.demo_episodes} scripted demonstrations "
                f"(behaviour cloning"
                + (f", {config.dagger_rounds} DAgger rounds" if config.dagger_rounds else "")
                + f" + DAPG's augmented gradient, initial log-std {config.init_log_std}"
                + (f", log-std floor {config.min_log_std}"
                   if config.min_log_std != config_lib.NPGConfig.min_log_std else "")
                + (", time observed" if config.observe_time else "")
                + (f" (clock {config.clock_steps} steps)" if config.clock_steps else "")
                + (f", policy {'x'.join(map(str, config.policy_hidden))}"
                   if tuple(config.policy_hidden) != config_lib.NPGConfig.policy_hidden
                   else "")
                + (f", {config.bc_epochs} cloning epochs"
                   if config.bc_epochs != config_lib.NPGConfig.bc_epochs else "")
                + (f", teacher {config.teacher} (grasp trials"
                   + (" and the bin round" if config.teacher in teacher_lib.BINNINGS
                      else "")
                   + " in each run's teacher.json"
                   + (", lookahead simulations in its demonstrations.json"
                      if config.teacher == "lookahead" else "") + ", on top)"
                   if config.teacher != "default" else "")
                + f"; {config.imitation_steps_per_run:,} env steps of demonstrations and "
                "DAgger on top of the budget)"
                if config.demo_episodes else
                f"; each policy a residual on its teacher's plan (teacher {config.teacher}"
                + (", grasp trials"
                   + (" and the bin round" if config.teacher in teacher_lib.BINNINGS else "")
                   + " in each run's teacher.json, on top" if config.teacher != "default"
                   else "")
                + "; initial log-std "
                f"{config.init_log_std}, log-std floor {config.min_log_std}"
                + (", time observed" if config.observe_time else "") + ")"
                if config.residual else "; from scratch")
             + ". Paper: from scratch, 5000 x 200 x 1000 (10^9 steps), 3 seeds.", ""]
    header = "| object | " + " | ".join(
        f"{a} (ours) | {a} (paper)" if a in ("joints", "synergy") else f"{a} (ours)"
        for a in config.action_spaces) + " |"
    lines += [header, "|---" * (header.count("|") - 1) + "|"]
    means = {a: [] for a in config.action_spaces}
    for name in config.objects:
        cells = []
        for space in config.action_spaces:
            rates = [100 * r["success_rate"] for r in results
                     if r.get("object") == name and r.get("action_space") == space]
            if rates:
                means[space].append(np.mean(rates))
                cells.append(f"{np.mean(rates):.1f} ± {np.std(rates):.1f} (n={len(rates)})")
            else:
                cells.append("not run")
            if space in ("joints", "synergy"):
                mean, std = PAPER_TABLE2[name][space]
                cells.append(f"{mean:.2f} ± {std:.2f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    paper_mean = {s: np.mean([PAPER_TABLE2[o][s][0] for o in PAPER_TABLE2])
                  for s in ("joints", "synergy")}
    cells = []
    for space in config.action_spaces:
        cells.append(f"{np.mean(means[space]):.1f}" if means[space] else "—")
        if space in paper_mean:
            cells.append(f"{paper_mean[space]:.2f}")
    lines.append("| **mean** | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _read_json(path: str) -> Dict:
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


def teacher_table(config: ExperimentConfig) -> str:
    """Markdown, one row per run: what taught it and how well (from its workdir files)."""
    def percent(value):
        return "—" if value is None else f"{100 * value:.0f}"

    lines = ["| object | action space | seed | teacher plan | grasp synergy | trial steps "
             "| lookahead steps | demonstrations % | last DAgger round % "
             "| clone (residual: start) % | final policy % |", "|---" * 11 + "|"]
    for name, space, seed in config.runs():
        run_dir = config.run_dir(name, space, seed)
        chosen = _read_json(os.path.join(run_dir, "teacher.json"))
        demos = _read_json(os.path.join(run_dir, "demonstrations.json"))
        result = _read_json(result_path(run_dir))
        plan = chosen.get("plan", {})
        bins = chosen.get("yaw_bins") if config.teacher in teacher_lib.BINNINGS else None
        if bins:  # the best of the bin round, which ranks on more episodes
            plan = teacher_lib.ranked_finalists(chosen)[bins["overall"]]
        synergy = plan.get("grasp_synergy")
        rounds = demos.get("dagger_clone_success_rates") or [None]
        geometry = plan.get("geometry", config.teacher if config.demo_episodes
                            or config.residual else "—")
        if config.teacher == "lookahead" and chosen:
            geometry = f"per episode among {len(chosen['finalists'])}; best: {geometry}"
        if bins and config.teacher in teacher_lib.RERANKING:
            geometry = f"{geometry} (rank {bins['overall'] + 1} of the trials)"
        elif bins:
            geometry = (f"per yaw bin ({len(bins['choice'])}), {len(set(bins['choice']))} "
                        f"of {len(chosen['finalists'])} finalists; best: {geometry}")
        lines.append(" | ".join([
            f"| {name}", space, str(seed), geometry,
            "—" if synergy is None else "(" + ", ".join(f"{v:g}" for v in synergy) + ")",
            f"{chosen['env_steps']:,}" if chosen else "0",
            f"{demos.get('teacher_simulated_steps', 0):,}",
            percent(demos.get("demo_success_rate")), percent(rounds[-1]),
            percent(start_success_rate(run_dir)),
            percent(result.get("success_rate"))]) + " |")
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


def yaw_bin_figure(config: ExperimentConfig, path: str) -> bool:
    """Per run of a `binned`, `reranked` or `turned` teacher: each finalist's success % in each
    yaw bin of its bin round, the bins' choices framed. False (nothing written) if no
    run has one."""
    panels = []
    for name, space, seed in config.runs():
        chosen = _read_json(os.path.join(config.run_dir(name, space, seed), "teacher.json"))
        if "yaw_bins" in chosen:
            panels.append((f"{name} {space} seed {seed}", chosen["yaw_bins"]))
    if not panels:
        return False
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle
    columns = min(3, len(panels))
    rows = -(-len(panels) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(5.2 * columns, 3.2 * rows),
                                squeeze=False)
    for axis, (title, bins) in zip(axes.flat, panels):
        counts = np.maximum(np.array(bins["episodes_per_bin"]), 1)
        rates = 100 * np.array(bins["successes"]) / counts
        image = axis.imshow(rates, vmin=0, vmax=100, cmap="viridis", aspect="auto")
        for k, j in enumerate(bins["choice"]):
            axis.add_patch(Rectangle((k - 0.5, j - 0.5), 1, 1, fill=False, ec="red", lw=2))
        width = 360 / len(bins["choice"])
        axis.set_xticks(range(len(bins["choice"])),
                        [f"{-180 + width * k:.0f}" for k in range(len(bins["choice"]))],
                        fontsize=7)
        axis.set(title=title, xlabel="object's initial yaw, bin start (degrees)",
                 ylabel="finalist (rank)")
        figure.colorbar(image, ax=axis, label="success %")
    for axis in list(axes.flat)[len(panels):]:
        axis.axis("off")
    figure.suptitle("The teacher's bin round (red: the plan each bin follows)")
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=80)
    plt.close(figure)
    fileio.atomic_write(path, buffer.getvalue())
    return True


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
        env = builder.make_env_factory(config.run_config(object_name, space, config.seeds[0]),
                                       run_dir)(seed=seed)  # its observations, its plan
        timestep = env.reset()
        shots = set(np.linspace(0, config.time_limit - 1, frames).astype(int).tolist())
        images = []
        for t in range(config.time_limit):
            if t in shots:
                images.append(env.physics.render(size, size, camera_id="fixed"))
            timestep = env.step(policy.mean(acting.flatten_observation(timestep.observation)))
            if timestep.last():
                break
        while len(images) < frames:
            images.append(images[-1])
        row = Image.fromarray(np.concatenate(images, axis=1))
        ImageDraw.Draw(row).text((6, 6), f"{object_name}: {space} policy", fill=(0, 0, 0))
        rows.append(np.asarray(row))
    with fileio.atomic_output(path) as tmp:
        Image.fromarray(np.concatenate(rows, axis=0)).save(tmp, format="PNG", optimize=True)
