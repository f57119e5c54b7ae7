"""The NPG training loop: sample, update, evaluate, log, checkpoint, resume.

Every random choice derives from (seed, iteration): episode seeds come from
`acting.episode_seeds`, the learner's own key lives in its checkpointed state.
So a run interrupted and resumed from its last checkpoint computes the same
numbers as one that never stopped.
"""

import collections
import csv
import dataclasses
import io
import json
import os
import pickle
import sys
import time
from typing import Any, Callable, Dict, List, Optional

import numpy as np
from absl import logging
from tqdm import tqdm

from synergy_suite.agents import executors as executors_lib
from synergy_suite.fileio import atomic_write
from synergy_suite.agents.npg import acting, builder, curriculum
from synergy_suite.agents.npg.config import NPGConfig, TrainConfig

CHECKPOINT_VERSION = 1
CHECKPOINT_NAME = "checkpoint.pkl"
START_NAME = "start.json"  # a residual run's policy before NPG (its teacher), scored
FINAL_NAME = "final.json"  # the final evaluation (TrainConfig.final_time_limit)
SELECTION_NAME = "selection.json"  # a residual run's policy against its plan alone
_EVAL_SALT = 7_919  # separates evaluation seeds from training seeds
_FINAL_SALT = 130_363  # the final evaluation's episodes: neither training's nor the teacher's
_SELECT_SALT = 52_711  # the selection's episodes: tuning episodes, never the final's
_FINAL_CHUNK = 10  # episodes between two updates of the final evaluation's progress bar


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used; it is left untouched."""


def config_from_dict(d: Dict[str, Any]) -> TrainConfig:
    d = dict(d)
    d.setdefault("physics", "dapg")  # saved before scenes existed: DAPG's was the only one
    d.pop("search_spread", None)  # saved while the semifinal's spread was a flag: now always
    from synergy_suite.tasks import mesh_object
    d["mesh"] = mesh_object.from_dict(d.get("mesh"))
    npg = dict(d.pop("npg"))
    for key in ("policy_hidden", "value_hidden"):
        npg[key] = tuple(npg[key])
    return TrainConfig(npg=NPGConfig(**npg), **d)


def save_checkpoint(path: str, state: Dict[str, Any]):
    atomic_write(path, pickle.dumps(dict(state, format_version=CHECKPOINT_VERSION),
                                    protocol=pickle.HIGHEST_PROTOCOL))


def load_checkpoint(path: str) -> Dict[str, Any]:
    """A checkpoint's contents, or a CheckpointError naming what is wrong."""
    try:
        with open(path, "rb") as f:
            state = pickle.load(f)
    except FileNotFoundError:
        raise
    except Exception as e:  # truncated, foreign or garbled file
        raise CheckpointError(
            f"{path} is not a readable checkpoint ({type(e).__name__}: {e}). It was left "
            "as is: move it away to start over, or use another --workdir.") from e
    if not isinstance(state, dict) or state.get("format_version") != CHECKPOINT_VERSION:
        version = state.get("format_version") if isinstance(state, dict) else None
        raise CheckpointError(f"{path} has checkpoint format {version!r}; this release "
                              f"reads format {CHECKPOINT_VERSION}")
    missing = {"config", "iteration", "learner", "history", "policy"} - set(state)
    if missing:
        raise CheckpointError(f"{path} lacks {sorted(missing)}")
    return state


BUNDLE_KEY = "synergy_bundle"  # the fingerprint of the bundle a policy decodes through


def bundle_of(env) -> Optional[str]:
    """The fingerprint of the synergy bundle `env`'s action space decodes with (None:
    joints, or a task without action spaces)."""
    space = getattr(getattr(env, "task", None), "action_space", None)
    return getattr(space, "bundle_fingerprint", None)


def check_bundle(state: Dict[str, Any], env, source: str):
    """A CheckpointError where the checkpoint's policy was made with another synergy
    bundle than `env` decodes with: its actions would mean other hand poses."""
    recorded, now = state.get(BUNDLE_KEY), bundle_of(env)
    if recorded is not None and recorded != now:
        space = env.task.action_space
        raise CheckpointError(
            f"{source} was trained with the synergy bundle {recorded}, but the bundle "
            f"loaded now ({getattr(space, 'bundle_dir', 'none')}) is {now}: its actions "
            "would mean other hand poses. Pass --synergy_dir=<the bundle it was trained "
            "with>, or train again.")


def final_env_factory(env_factory, config: TrainConfig):
    """The run's environment recipe at the final evaluation's horizon. The clock stays
    training's, so a policy that observes time reads it as it learned it; a residual's
    plan may re-grasp `final_retries` times."""
    factory = dataclasses.replace(env_factory, time_limit=config.final_time_limit,
                                  clock_steps=env_factory.clock_steps or config.time_limit)
    if factory.base_plan is not None and config.final_retries:
        factory = dataclasses.replace(factory, base_plan=dataclasses.replace(
            factory.base_plan, retries=config.final_retries))
    return factory


def final_seeds(config: TrainConfig, episodes: Optional[int] = None) -> List[int]:
    """The final evaluation's episode seeds (its first `episodes`; default all)."""
    return acting.episode_seeds(config.seed + _FINAL_SALT, 0,
                                config.final_episodes if episodes is None else episodes)


def select_seeds(config: TrainConfig) -> List[int]:
    """The episode seeds on which a residual run chooses between its policy and its plan."""
    return acting.episode_seeds(config.seed + _SELECT_SALT, 0, config.select_episodes)


def outcome_counts(episodes) -> Dict[str, int]:
    """Episodes per outcome (the task's words: success, no_lift, dropped, ...), the most
    frequent first; empty where the task names none. Why: a success rate cannot say
    whether the grasp or the carry fails."""
    return dict(collections.Counter(e.outcome for e in episodes if e.outcome).most_common())


def zero_residual(snapshot):
    """The policy snapshot whose mean action is zero: a residual run's plan alone."""
    weights = [(np.asarray(w), np.asarray(b)) for w, b in snapshot["weights"]]
    w, b = weights[-1]
    return dict(snapshot, weights=weights[:-1] + [(np.zeros_like(w), np.zeros_like(b))])


def evaluate_snapshot(executor, snapshot, config: TrainConfig, iteration: int):
    """Deterministic (mean) policy on `eval_episodes` seeded episodes."""
    seeds = acting.episode_seeds(config.seed + _EVAL_SALT, iteration, config.eval_episodes)
    episodes = executor.collect(snapshot, seeds, deterministic=True)
    return (float(np.mean([e.success for e in episodes])),
            float(np.mean([e.episode_return for e in episodes])))


class TrainingLoop:
    """Runs (or resumes) one training run in `workdir`."""

    def __init__(self, config: TrainConfig, workdir: str,
                 env_factory: Optional[Callable] = None,
                 executor: Optional[executors_lib.Executor] = None,
                 progress: bool = True):
        self._config, self._workdir, self._progress = config, workdir, progress
        # A residual run's teacher chooses its plan here (trials, kept in teacher.json).
        self._env_factory = env_factory or builder.make_env_factory(config, workdir,
                                                                    progress)
        env = self._env_factory()
        self._obs_dim, self._action_dim = builder.environment_shapes(env)
        self._bundle = bundle_of(env)
        self._learner = builder.make_learner(config, self._obs_dim, self._action_dim)
        self._executor = executor or executors_lib.make(
            config.executor, self._env_factory, config.num_actors, config.ray_address)
        self._history: List[Dict[str, float]] = []
        self._iteration = 0
        self._stage = 0  # of the start-state curriculum, where the config has one
        self._selection: Optional[Dict[str, Any]] = None  # of the policy's last iteration
        self._checkpoint_path = os.path.join(workdir, CHECKPOINT_NAME)
        resumed = self._restore_if_present(env)
        self._trajectories = self._start_states(env) if config.curriculum_stages else None
        if config.demo_episodes:
            self._use_demonstrations(env, warm_start=not resumed)
        if config.residual and not resumed:
            self._evaluate_start()

    def _start_states(self, env):
        """The curriculum's start states: the teacher's successful episodes, recorded
        once on tuning seeds and kept in the workdir."""
        from synergy_suite.experts import search
        from synergy_suite.tasks import incremental, start_states
        config = self._config
        try:
            plan = builder.teacher_plan(config, self._env_factory, self._workdir,
                                        self._progress)
            plain = env.wrapped if isinstance(env, incremental.IncrementalEnvironment) else env
            trajectories = curriculum.load_or_record(
                self._workdir, plain, plan, config.curriculum_episodes, config.seed,
                config.curriculum_every, self._progress)
        except (start_states.StartStateError, search.TeacherError) as e:
            raise CheckpointError(str(e)) from e
        self._say(f"curriculum: {len(trajectories.states)} of {config.curriculum_episodes} "
                  f"teacher episodes relocated the object; stage {self._stage + 1} of "
                  f"{config.curriculum_stages}")
        return trajectories

    @property
    def schedule(self) -> Optional[curriculum.Schedule]:
        config = self._config
        return (curriculum.Schedule(config.curriculum_stages, config.curriculum_threshold)
                if config.curriculum_stages else None)

    @property
    def stage(self) -> int:
        """The curriculum's stage (0-based; its last starts at the task's own states)."""
        return self._stage

    def _evaluate_start(self):
        """A residual run's zero policy, which is its teacher's plan, scored as the final
        policy will be (iteration 0's seeds), so the NPG phase's share is visible."""
        rate, mean_return = evaluate_snapshot(
            self._executor, self._learner.get_variables(["policy"])[0], self._config, 0)
        self._say(f"the residual policy starts as its teacher: {100 * rate:.0f} % success "
                  f"on {self._config.eval_episodes} evaluation episodes")
        atomic_write(os.path.join(self._workdir, START_NAME), json.dumps(
            dict(start_eval_success_rate=rate, start_eval_return=mean_return),
            indent=1).encode())
        self.checkpoint()

    @property
    def learner(self):
        return self._learner

    @property
    def history(self) -> List[Dict[str, float]]:
        return self._history

    @property
    def iteration(self) -> int:
        return self._iteration

    def _use_demonstrations(self, env, warm_start: bool):
        """Scripted demonstrations (collected once, kept in the workdir): behaviour
        cloning on a fresh run, DAPG's augmented gradient on every run."""
        from synergy_suite.agents.npg import demonstrations
        from synergy_suite.experts import search
        config = self._config
        try:
            plan = builder.teacher_plan(config, self._env_factory, self._workdir,
                                        self._progress)
            demos = demonstrations.load_or_collect(
                self._workdir, env, config.demo_episodes, config.seed, self._obs_dim,
                self._action_dim, progress=self._progress, plan=plan)
        except (demonstrations.DemonstrationError, search.TeacherError) as e:
            raise CheckpointError(str(e)) from e
        self._learner.set_demonstrations(demos.observations, demos.actions)
        if not warm_start:
            return
        fit = self._learner.warm_start(demos.observations, demos.actions)
        summary = dict(episodes=demos.episodes, steps=len(demos.observations),
                       demo_success_rate=demos.success_rate,
                       demo_mean_return=float(np.mean(demos.episode_returns)), **fit)
        self._say(f"behaviour cloning on {demos.episodes} demonstrations "
                  f"({100 * demos.success_rate:.0f} % successful)")
        # The clone NPG starts from, evaluated as the final policy will be (iteration 0's
        # seeds): what imitation alone achieves, so the NPG phase's share is visible.
        summary["clone_eval_success_rate"], summary["clone_eval_return"] = evaluate_snapshot(
            self._executor, self._learner.get_variables(["policy"])[0], config, 0)
        self._say(f"the clone NPG starts from: {100 * summary['clone_eval_success_rate']:.0f}"
                  f" % success on {config.eval_episodes} evaluation episodes")
        atomic_write(os.path.join(self._workdir, "demonstrations.json"),
                     json.dumps(summary, indent=1).encode())
        self.checkpoint()

    def _restore_if_present(self, env) -> bool:
        if not os.path.exists(self._checkpoint_path):
            return False
        state = load_checkpoint(self._checkpoint_path)
        saved = config_from_dict(state["config"])
        diff = saved.resumable_with(self._config)
        if diff:
            details = ", ".join(f"{k}: checkpoint {a!r} vs now {b!r}" for k, (a, b) in diff.items())
            raise CheckpointError(f"{self._checkpoint_path} belongs to a different run "
                                  f"({details}); use another --workdir to start a new one")
        check_bundle(state, env, self._checkpoint_path)
        try:
            self._learner.restore(state["learner"])
        except ValueError as e:
            raise CheckpointError(f"{self._checkpoint_path}: {e}") from e
        self._iteration, self._history = int(state["iteration"]), list(state["history"])
        self._stage = int(state.get("curriculum_stage", 0))
        self._selection = state.get("selection")
        self._write_csv()  # drop rows logged after the checkpoint: they are redone
        self._say(f"resumed {self._workdir} at iteration {self._iteration} of "
                  f"{self._config.iterations}")
        return True

    def _say(self, message: str):
        """A line for the log and, with progress on, the terminal (above any bar)."""
        if self._progress:
            tqdm.write(message, file=sys.stderr)
        else:
            logging.info("%s", message)

    def checkpoint(self):
        save_checkpoint(self._checkpoint_path, {
            "config": dataclasses.asdict(self._config), "iteration": self._iteration,
            "learner": self._learner.save(), "history": self._history,
            "policy": self._learner.get_variables(["policy"])[0],
            "shapes": (self._obs_dim, self._action_dim), "curriculum_stage": self._stage,
            "selection": self._selection, BUNDLE_KEY: self._bundle})

    def run(self, stop_after: Optional[int] = None) -> List[Dict[str, float]]:
        """Train to config.iterations (or stop early after `stop_after` iterations,
        without a final checkpoint, as a crash would)."""
        config = self._config
        writer = self._tensorboard()
        bar = tqdm(total=config.iterations, initial=self._iteration,
                   desc=f"NPG {config.task}", unit="it", disable=not self._progress,
                   dynamic_ncols=True)
        steps = self._history[-1]["env_steps"] if self._history else 0
        done = 0
        try:
            while self._iteration < config.iterations:
                row = self._one_iteration(steps)
                steps = row["env_steps"]
                self._history.append(row)
                self._append_csv(row)
                if writer is not None:
                    for key, value in row.items():
                        if key != "iteration" and np.isfinite(value):
                            writer.add_scalar(key, value, global_step=int(steps))
                bar.update(1)
                bar.set_postfix(dict(env_steps=f"{int(steps):,}",
                                     success=f"{100 * row['success_rate']:.0f}%",
                                     ret=f"{row['mean_return']:.1f}",
                                     sps=f"{row['steps_per_second']:.0f}"))
                if np.isfinite(row["eval_success_rate"]):
                    self._say(f"iteration {self._iteration}/{config.iterations}, "
                              f"{int(steps):,} env steps: evaluation "
                              f"{100 * row['eval_success_rate']:.0f} % success, return "
                              f"{row['eval_return']:.1f} ({config.eval_episodes} episodes)")
                done += 1
                if stop_after is not None and done >= stop_after:
                    return self._history
                if (self._iteration % config.checkpoint_every == 0
                        or self._iteration == config.iterations):
                    self.checkpoint()
        finally:
            bar.close()
            if writer is not None:
                writer.close()
        self.plot()
        return self._history

    def _one_iteration(self, steps_before):
        config = self._config
        seeds = acting.episode_seeds(config.seed, self._iteration,
                                     config.episodes_per_iteration)
        stage = self._stage
        if self._trajectories is not None:
            starts = curriculum.episode_starts(self._trajectories, self.schedule, stage,
                                               config.seed, self._iteration, len(seeds))
            seeds = list(zip(seeds, starts))
        snapshot = self._learner.get_variables(["policy"])[0]
        start = time.perf_counter()
        episodes = self._executor.collect(snapshot, seeds)
        sample_time = time.perf_counter() - start
        metrics = self._learner.step(episodes)
        self._iteration += 1
        batch_steps = sum(e.length for e in episodes)
        row = {
            "iteration": self._iteration,
            "env_steps": steps_before + batch_steps,
            "mean_return": float(np.mean([e.episode_return for e in episodes])),
            "success_rate": float(np.mean([e.success for e in episodes])),
            "steps_per_second": batch_steps / max(sample_time, 1e-9),
            "time_sampling": sample_time,
            "eval_success_rate": float("nan"),
            "eval_return": float("nan"),
            **metrics,
        }
        if self._trajectories is not None:
            row["curriculum_stage"] = stage + 1
            row["start_fraction"] = self.schedule.window(stage)[0]
            self._stage = self.schedule.next_stage(stage, row["success_rate"])
            if self._stage != stage:
                low, high = self.schedule.window(self._stage)
                where = ("the task's own initial states" if self._stage == self.schedule.last
                         else f"{100 * low:.0f}-{100 * high:.0f} % along the teacher's episodes")
                self._say(f"curriculum: {100 * row['success_rate']:.0f} % success at iteration "
                          f"{self._iteration}; episodes now start at {where} (stage "
                          f"{self._stage + 1} of {self.schedule.stages})")
        if self._iteration % config.eval_every == 0 or self._iteration == config.iterations:
            row["eval_success_rate"], row["eval_return"] = evaluate_snapshot(
                self._executor, self._learner.get_variables(["policy"])[0], config,
                self._iteration)
        return row

    def select(self) -> Optional[Dict[str, Any]]:
        """A residual run's choice before its final evaluation: the trained policy and
        its plan alone on `select_episodes` tuning episodes at the final horizon. Where
        the plan relocates more often, the policy's last layer is zeroed (it becomes the
        plan) and checkpointed, so eval.py and shipping see what was kept. Kept in the
        checkpoint with the iteration it judged: a resumed run does not repeat it."""
        config = self._config
        if not (config.select_episodes and config.residual and config.final_time_limit):
            return None
        if self._selection is not None and self._selection["iteration"] == self._iteration:
            return self._selection
        policy = self._learner.get_variables(["policy"])[0]
        scores = self._score_at_final_horizon(
            [("policy", policy), ("plan", zero_residual(policy))], select_seeds(config),
            "choice")
        kept = "plan" if scores["plan"]["success_rate"] > scores["policy"]["success_rate"] \
            else "policy"
        if kept == "plan":
            self._learner.zero_mean_output()
        self._selection = dict(
            iteration=self._iteration, kept=kept, episodes=config.select_episodes,
            time_limit=config.final_time_limit, retries=config.final_retries,
            **{f"{name}_{key}": value for name, score in scores.items()
               for key, value in score.items() if key != "successes"})
        self.checkpoint()  # first: the kept policy and its record travel together
        atomic_write(os.path.join(self._workdir, SELECTION_NAME),
                     json.dumps(self._selection, indent=1).encode())
        self._say(f"choice at {config.final_time_limit} steps on {config.select_episodes} "
                  f"episodes: policy {100 * scores['policy']['success_rate']:.0f} %, plan "
                  f"alone {100 * scores['plan']['success_rate']:.0f} %: keeps the {kept}")
        return self._selection

    def _score_at_final_horizon(self, snapshots, seeds, stage: str):
        """{name: successes, success rate, mean return, env steps} of each (name,
        snapshot) on `seeds`, deterministic, at the final horizon, with a progress bar."""
        config = self._config
        factory = final_env_factory(self._env_factory, config)
        executor = executors_lib.make(config.executor, factory, config.num_actors,
                                      config.ray_address)
        scores = {}
        try:
            for name, snapshot in snapshots:
                episodes = []
                label = "the plan alone" if name == "plan" else "the policy"
                with tqdm(total=len(seeds), desc=f"{stage}, {label}, at "
                          f"{config.final_time_limit} steps", unit="episode",
                          disable=not self._progress, dynamic_ncols=True) as bar:
                    for i in range(0, len(seeds), _FINAL_CHUNK):
                        chunk = seeds[i:i + _FINAL_CHUNK]
                        episodes += executor.collect(snapshot, chunk, deterministic=True)
                        bar.update(len(chunk))
                        bar.set_postfix(success=f"{100 * np.mean([e.success for e in episodes]):.0f}%")
                scores[name] = dict(
                    successes=[bool(e.success) for e in episodes],
                    success_rate=float(np.mean([e.success for e in episodes])),
                    mean_return=float(np.mean([e.episode_return for e in episodes])),
                    env_steps=int(sum(e.length for e in episodes)),
                    outcomes=outcome_counts(episodes))
        except BaseException:  # interrupted: stop its actors at once
            executor.close(terminate=True)
            raise
        executor.close()
        return scores

    def final_evaluation(self) -> Optional[Dict[str, float]]:
        """The last stage: the final policy on `final_episodes` episodes at the final
        horizon (None where the config asks for none), after a residual run's `select`.
        Kept in final.json, so a resumed run does not repeat it; a larger `iterations`
        later scores the new policy."""
        config = self._config
        if not config.final_time_limit:
            return None
        selection = self.select()
        kept = None if selection is None else selection["kept"]
        path = os.path.join(self._workdir, FINAL_NAME)
        if os.path.exists(path):
            with open(path) as f:
                saved = json.load(f)
            if saved.get("iteration") == self._iteration and saved.get("kept") == kept:
                return saved
        seeds = final_seeds(config)
        start = time.perf_counter()
        policy = self._learner.get_variables(["policy"])[0]
        result = dict(iteration=self._iteration, time_limit=config.final_time_limit,
                      retries=config.final_retries, kept=kept)
        # A residual's plan alone (the zero residual) on the same episodes: its share.
        # Where the choice kept the plan, the policy is the plan: scored once.
        scored = [("policy", policy)] + ([("plan", zero_residual(policy))]
                                         if config.residual and kept != "plan" else [])
        scores = self._score_at_final_horizon(scored, seeds, "final evaluation")
        if config.residual and kept == "plan":
            scores["plan"] = scores["policy"]
        for name, score in scores.items():
            prefix = "" if name == "policy" else "plan_"
            result.update({f"{prefix}{key}": value for key, value in score.items()})
        from synergy_suite import versions
        result.update(episodes=len(seeds), wall_seconds=time.perf_counter() - start,
                      versions=versions.report())
        atomic_write(path, json.dumps(result, indent=1).encode())
        return result

    # ---- logs ------------------------------------------------------------------------
    def _tensorboard(self):
        try:
            from tensorboardX import SummaryWriter
        except ImportError:
            logging.warning("tensorboardX is not installed: no TensorBoard events")
            return None
        return SummaryWriter(os.path.join(self._workdir, "tensorboard"))

    @property
    def csv_path(self):
        return os.path.join(self._workdir, "progress.csv")

    def _write_csv(self):
        if not self._history:
            if os.path.exists(self.csv_path):
                os.unlink(self.csv_path)
            return
        # Columns of every row, in first-seen order: a run resumed by a newer release
        # may log metrics its older rows lack (written as nan).
        fields = list(dict.fromkeys(k for row in self._history for k in row))
        out = io.StringIO()
        writer = csv.DictWriter(out, fieldnames=fields, restval="nan")
        writer.writeheader()
        writer.writerows(self._history)
        atomic_write(self.csv_path, out.getvalue().encode())

    def _csv_header(self) -> Optional[List[str]]:
        if not os.path.exists(self.csv_path):
            return None
        with open(self.csv_path, newline="") as f:
            return next(csv.reader(f), None)

    def _append_csv(self, row):
        header = self._csv_header()
        if header is not None and header != list(row):
            self._write_csv()  # new or missing columns: rewrite the whole file (atomic)
            return
        os.makedirs(self._workdir, exist_ok=True)
        with open(self.csv_path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(row))
            if header is None:
                writer.writeheader()
            writer.writerow(row)

    def plot(self, path: Optional[str] = None) -> str:
        """Learning curves (return and success against environment steps) as PNG."""
        return plot_history(self._history, path or os.path.join(self._workdir,
                                                                 "learning_curve.png"),
                            title=f"NPG on {self._config.task} ({self._config.action_space})")

    def close(self, terminate: bool = False):
        """Stops the actors; `terminate`: at once, mid-episode (an interrupted run)."""
        self._executor.close(terminate=terminate)


def plot_history(history, path: str, title: str = "") -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([r["env_steps"] for r in history], float) / 1e6
    fig, (ax_return, ax_success) = plt.subplots(1, 2, figsize=(11, 4))
    sampled, evaluation = dict(color="C0", label="sampled (stochastic)"), dict(
        color="C1", marker="o", label="evaluation (mean policy)")
    ax_return.plot(steps, [r["mean_return"] for r in history], **sampled)
    ax_success.plot(steps, [100 * r["success_rate"] for r in history], **sampled)
    evaluated = [(r["env_steps"] / 1e6, r["eval_return"], r["eval_success_rate"])
                 for r in history if np.isfinite(r.get("eval_return", np.nan))]
    if evaluated:
        e_steps, e_return, e_success = map(np.array, zip(*evaluated))
        ax_return.plot(e_steps, e_return, **evaluation)
        ax_success.plot(e_steps, 100 * e_success, **evaluation)
    ax_return.set(xlabel="environment steps (millions)", ylabel="episode return")
    ax_success.set(xlabel="environment steps (millions)", ylabel="success rate (%)",
                   ylim=(-2, 102))
    for ax in (ax_return, ax_success):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    atomic_write(path, buffer.getvalue())
    return path
