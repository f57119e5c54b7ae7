"""The teacher search: the scripted plan of a run, chosen by trial on tuning episodes.

Why a search: one fixed plan teaches each object and action space only as well as
that plan can act there; its z = 0 grasp holds the camera, hammer and flashlight
in no episode. So every run chooses, by code and within one fixed budget, what
the hand-tuned results once chose per object:
- geometry (each raised where the hand would start in the object, as the grasp
  data's placements are): the default plan; the grasp-aligned one (hand turned to the object's
  yaw, set back as in the grasp data); that one turned level (the palm turned
  about the vertical with the wrist's help, set back along the world's -y) and
  the same `level_near` m nearer; each also with the wrist raised while
  approaching and lowered while closing; each also aiming `grasp_depths` below
  the grasp centre;
- in the synergy spaces, the grasp synergy the fingers close to (a grid of
  `levels` per coordinate), and in synergy_grip how far they grip (`grips`);
- at the scoring horizon, the closing schedule and the re-grasps.
Rounds, each on fresh episodes, the arm always feeding its gravity forward:
1. screen: every candidate runs `screen_episodes` at the training horizon;
2. semifinal: the `semifinalists` best, at most semifinalists / geometries of any one
   geometry, run `semifinal_episodes` more, ranked on all;
3. final: the `finalists` best run `final_episodes` more;
4. horizon: every finalist with every closing duration runs `horizon_episodes` at
   the run's scoring horizon with its re-grasps (TrainConfig.final_time_limit and
   final_retries). Why: the paper scores at 1000 steps, where a plan may try again, and which plan
   gains most from that is not the 200-step winner.
5. confirm: the `confirmed` best at the horizon run `confirm_episodes` more there,
   ranked on all; the most successful (then the highest mean return) teaches. Why:
   the best of many trials on few episodes is mostly the luckiest (its score falls
   back on fresh episodes), so the choice is made on more episodes where it is close.
Every episode is seeded from the run's seed with a salt of its own (tuning
episodes: never the training or evaluation ones), so the choice is deterministic;
it is kept in the workdir (`teacher.json`) with the env steps it cost. Until then
each finished trial is appended to `teacher_trials.jsonl` there, so a search that
is stopped resumes at its next trial and chooses what an unbroken one would.
"""

import collections
import concurrent.futures
import dataclasses
import hashlib
import itertools
import json
import os
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from tqdm import tqdm

from synergy_suite import processes
from synergy_suite.fileio import atomic_write
from synergy_suite.tasks import seeding

TEACHERS = ("default", "search")
HELP = ("Scripted plan of the demonstrations and of a residual policy: default (one "
        "fixed plan), or search (chosen by trial on the run's own tuning episodes: "
        "geometry, grasp synergy, closing schedule at the scoring horizon; "
        "experts/search.py).")
FILE_NAME = "teacher.json"
BUNDLE_KEY = "synergy_bundle"  # in teacher.json: the bundle its grasp synergy decodes through
TRIALS_NAME = "teacher_trials.jsonl"  # the finished trials of a search not yet chosen
_SELECTION_SALT = 7_331  # tuning episodes differ from demonstrations, training, evaluation


class TeacherError(ValueError):
    """A teacher file in a workdir that cannot be used; names the file."""


@dataclasses.dataclass(frozen=True)
class Search:
    """The teacher search's candidates and budget (module docstring)."""
    levels: Tuple[float, ...] = (-1.0, 0.0, 1.0)
    grips: Tuple[float, ...] = (0.0, 1.0)  # synergy_grip: R(z), the full squeeze
    approach_wrist: float = -0.5  # rad, the wrist-up geometries
    grasp_depths: Tuple[float, ...] = (0.0, 0.02)  # m below the grasp centre
    level_near: float = 0.02  # m nearer, the second level-turned geometry
    screen_episodes: int = 2
    semifinalists: int = 32
    semifinal_episodes: int = 6
    finalists: int = 8
    final_episodes: int = 24
    close_durations: Tuple[int, ...] = (20, 40)  # steps from close_at to carry_at
    horizon_episodes: int = 24
    confirmed: int = 4
    confirm_episodes: int = 48

    def __post_init__(self):
        if (len(self.levels) < 1 or self.screen_episodes < 1 or self.finalists < 1
                or self.final_episodes < 1 or self.horizon_episodes < 1):
            raise ValueError("a teacher search needs levels and at least one screen "
                             "episode, finalist, final and horizon episode")
        if self.semifinalists < 0 or (self.semifinalists and self.semifinal_episodes < 1):
            raise ValueError("semifinalists must be >= 0, and a semifinal needs episodes; "
                             f"got {self.semifinalists} x {self.semifinal_episodes}")
        if self.confirmed < 0 or (self.confirmed and self.confirm_episodes < 1):
            raise ValueError("confirmed must be >= 0, and a confirmation needs episodes; "
                             f"got {self.confirmed} x {self.confirm_episodes}")
        if not all(-1.0 <= v <= 1.0 for v in self.levels):
            raise ValueError(f"levels must lie in [-1, 1], got {self.levels}")
        if not self.grips or not all(0.0 <= g <= 1.0 for g in self.grips):
            raise ValueError(f"grips must lie in [0, 1], got {self.grips}")
        if len(self.grasp_depths) < 1 or not all(0.0 <= d < 0.1 for d in self.grasp_depths):
            raise ValueError(f"grasp_depths must lie in [0, 0.1) m, got {self.grasp_depths}")
        if not 0.0 < self.level_near < 0.1:
            raise ValueError(f"level_near must lie in (0, 0.1) m, got {self.level_near}")
        if not self.close_durations or any(d < 1 for d in self.close_durations):
            raise ValueError(f"close_durations must be positive, got {self.close_durations}")


    def scaled(self, budget: float) -> "Search":
        """This search with its episode counts and finalists times `budget` (at least
        one each): a quicker and noisier choice for budget < 1."""
        if not budget > 0:
            raise ValueError(f"a search budget must be positive, got {budget}")
        if budget == 1.0:
            return self
        more = lambda n: max(1, round(n * budget))
        return dataclasses.replace(
            self, screen_episodes=more(self.screen_episodes),
            semifinalists=more(self.semifinalists) if self.semifinalists else 0,
            semifinal_episodes=more(self.semifinal_episodes), finalists=more(self.finalists),
            final_episodes=more(self.final_episodes),
            horizon_episodes=more(self.horizon_episodes),
            confirmed=more(self.confirmed) if self.confirmed else 0,
            confirm_episodes=more(self.confirm_episodes))


SEARCH = Search()  # the recipe's


def check_name(name: str) -> str:
    if name not in TEACHERS:
        raise ValueError(f"unknown teacher {name!r}; known: {', '.join(TEACHERS)}")
    return name


def _score(env, plan, seeds: Sequence[int]) -> Tuple[int, float]:
    """(successes, mean return) of the scripted plan on these episodes."""
    from synergy_suite.experts import plans
    policy = plans.ScriptedRelocatePolicy(env, plan)
    successes, total = 0, 0.0
    for seed in seeds:
        seeding.seed_environment(env, seed)
        timestep = env.reset()
        while not timestep.last():
            timestep = env.step(policy(timestep))
            total += timestep.reward
        successes += bool(env.task.episode_success)
    return successes, total / len(seeds)


_WORKER_ENV = None


def _init_worker(factory):
    global _WORKER_ENV  # one environment per worker process, built once
    _WORKER_ENV = factory()


def _score_in_worker(candidate, seeds, retries):
    return _score(_WORKER_ENV, dataclasses.replace(plan_from(candidate), retries=retries), seeds)


class TrialJournal:
    """The finished trials of one search, one JSON line each, appended as they end.
    A trial is keyed by everything its score depends on (plan, episodes, re-grasps,
    horizon), so a resumed search reuses exactly the trials it would run again.
    A line cut short by a crash is ignored (that trial runs again). In a synergy
    space the bundle's fingerprint is part of every key: trials scored through
    another bundle are never reused."""

    def __init__(self, path: Optional[str], bundle: Optional[str] = None):
        self.path, self.bundle, self._scores, self._cut = path, bundle, {}, False
        if path is None or not os.path.exists(path):
            return
        with open(path) as f:
            text = f.read()
        self._cut = bool(text) and not text.endswith("\n")
        for line in text.splitlines():
            try:
                row = json.loads(line)
                self._scores[row["key"]] = (int(row["successes"]), float(row["mean_return"]))
            except (ValueError, KeyError, TypeError):
                continue

    def __len__(self):
        return len(self._scores)

    def key(self, candidate: Dict, seeds: Sequence[int], retries: int,
            time_limit: int) -> str:
        text = json.dumps([candidate, [int(s) for s in seeds], retries, time_limit]
                          + ([self.bundle] if self.bundle else []), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def get(self, key: str) -> Optional[Tuple[int, float]]:
        return self._scores.get(key)

    def put(self, key: str, score: Tuple[int, float]):
        self._scores[key] = score
        if self.path is None:
            return
        os.makedirs(os.path.dirname(os.path.abspath(self.path)), exist_ok=True)
        with open(self.path, "a") as f:
            if self._cut:  # end the cut line, so this one stays whole
                f.write("\n")
                self._cut = False
            f.write(json.dumps(dict(key=key, successes=int(score[0]),
                                    mean_return=float(score[1]))) + "\n")

    def remove(self):
        if self.path is not None and os.path.exists(self.path):
            os.unlink(self.path)


class _Trials:
    """Scores (candidate, seeds) jobs here on `env`, or in `workers` spawned processes
    that each build the same task from `factory`. Each job's score depends on its plan
    and seeds only, so the choice is the same however many workers ran it."""

    def __init__(self, env, factory: Optional[Callable] = None, workers: int = 1,
                 journal: Optional[TrialJournal] = None):
        self._env, self._pool = env, None
        self._journal = TrialJournal(None) if journal is None else journal
        if factory is not None and workers > 1:
            self._pool = processes.spawn_pool(workers, _init_worker, (factory,))

    def score(self, jobs, desc: str, progress: bool, retries: int = 0):
        """[(successes, mean return)] of each (candidate, seeds) job, in order; the
        journal's trials are reused and each new one is added to it as it ends."""
        time_limit = self._env.task.config.time_limit
        keys = [self._journal.key(c, s, retries, time_limit) for c, s in jobs]
        scores = [self._journal.get(k) for k in keys]
        todo = [i for i, score in enumerate(scores) if score is None]
        bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc=desc, unit="plan",
                   disable=not progress)
        try:
            if self._pool is None:
                for i in todo:
                    candidate, seeds = jobs[i]
                    scores[i] = _score(self._env, dataclasses.replace(
                        plan_from(candidate), retries=retries), seeds)
                    self._journal.put(keys[i], scores[i])
                    bar.update(1)
                return scores
            futures = {self._pool.submit(_score_in_worker, *jobs[i], retries): i
                       for i in todo}
            for future in concurrent.futures.as_completed(futures):
                i = futures[future]
                scores[i] = future.result()
                self._journal.put(keys[i], scores[i])
                bar.update(1)
            return scores
        finally:
            bar.close()

    def close(self, terminate: bool = False):
        if self._pool is not None:
            processes.stop_pool(self._pool, terminate)


def candidate_plans(env, search: Search = SEARCH) -> List[Dict]:
    """Every (geometry, grasp synergy) the search screens, as plan keyword arguments."""
    from synergy_suite.experts import plans
    space = env.task.action_space
    if space.name == "joints":
        grid = [None]  # the scripted power grasp: nothing to choose
    else:
        size = plans.grasp_synergy_size(space)
        grid = [tuple(p) for p in itertools.product(search.levels, repeat=size)]
    arm = dict(gravity_compensation=True, clear_placement=True)
    aligned = plans.RelocatePlan.grasp_aligned(plans.grasp_data_set_back(env), **arm)
    level = dataclasses.replace(aligned, level_turn=True, wrist_turn=True,
                                world_set_back=True)
    geometries = {
        "default": plans.RelocatePlan(**arm), "grasp_aligned": aligned,
        "grasp_aligned_level": level,
        "grasp_aligned_level_near": dataclasses.replace(
            level, set_back=max(0.0, level.set_back - search.level_near))}
    geometries.update({f"{g}_wrist_up": dataclasses.replace(
        plan, approach_wrist=search.approach_wrist) for g, plan in list(geometries.items())})
    geometries = {f"{g}_depth{depth * 100:g}cm" if depth else g:
                  dataclasses.replace(plan, grasp_depth=depth)
                  for g, plan in geometries.items() for depth in search.grasp_depths}
    grips = search.grips if space.name == "synergy_grip" else (0.0,)
    return [dict(dataclasses.asdict(plan), grasp_synergy=synergy, grip=grip, geometry=g)
            for g, plan in geometries.items() for synergy in grid for grip in grips]


def plan_from(candidate: Dict):
    """The RelocatePlan of a candidate (as candidate_plans or teacher.json hold it)."""
    from synergy_suite.experts import plans
    fields = {k: v for k, v in candidate.items() if k != "geometry"}
    if fields.get("grasp_synergy") is not None:
        fields["grasp_synergy"] = tuple(float(v) for v in fields["grasp_synergy"])
    return plans.RelocatePlan(**fields)


def _closing(candidate: Dict, duration: int) -> Dict:
    """The candidate closing its fingers over `duration` steps from its close_at."""
    return dict(candidate, carry_at=candidate["close_at"] + duration)


def _ranked(scored):
    """(successes, mean return, index) best first; ties: the candidate order."""
    return sorted(scored, key=lambda t: (-t[0], -t[1], t[2]))


def _spread(ranked, candidates: List[Dict], count: int):
    """The `count` best of `ranked`, at most ceil(count / geometries) of any one
    geometry. Why: two screen episodes rank thousands of candidates mostly by how fast
    their luckiest grasps relocate, so an unspread cut can fill the semifinal with
    one geometry and drop the one that relocates most often at the horizon."""
    quota = -(-count // len({c["geometry"] for c in candidates}))
    taken, per_geometry = [], collections.Counter()
    for entry in ranked:
        geometry = candidates[entry[2]]["geometry"]
        if per_geometry[geometry] < quota:
            per_geometry[geometry] += 1
            taken.append(entry)
            if len(taken) == count:
                break
    return taken


def search_plan(env, seed: int, search: Search = SEARCH, horizon_env=None,
                retries: int = 0, progress: bool = True, factory: Optional[Callable] = None,
                horizon_factory: Optional[Callable] = None, workers: int = 1,
                journal: Optional[TrialJournal] = None) -> Dict[str, object]:
    """The rounds of the module docstring on `env` (the training horizon) and
    `horizon_env` (the same task at the scoring horizon, where plans re-grasp up to
    `retries` times; None: no horizon round). With `factory` (and `horizon_factory`)
    building those tasks, `workers` processes share each round. Trials already in
    `journal` are reused; new ones are added to it. Returns the chosen plan, every
    finalist's scores and the env steps spent (the reused trials' included)."""
    candidates = candidate_plans(env, search)
    rounds = [seeding.episode_seeds(seed + _SELECTION_SALT, r, n) for r, n in enumerate(
        (search.screen_episodes, search.final_episodes, search.semifinal_episodes))]
    screen_seeds, final_seeds, semifinal_seeds = rounds
    time_limit = env.task.config.time_limit
    episodes = 0
    trials = _Trials(env, factory, workers, journal)
    try:
        scores = trials.score([(c, screen_seeds) for c in candidates],
                              "teacher search: screen", progress)
        episodes += len(candidates) * search.screen_episodes
        ranked = _ranked([(*score, i) for i, score in enumerate(scores)])
        if search.semifinalists:  # more episodes for the best screened, ranked on all
            best = _spread(ranked, candidates, search.semifinalists)
            more = trials.score([(candidates[i], semifinal_seeds) for _, _, i in best],
                                "teacher search: semifinal", progress)
            pooled = []
            for (successes, mean_return, i), (extra, extra_return) in zip(best, more):
                total = (mean_return * search.screen_episodes
                         + extra_return * search.semifinal_episodes)
                pooled.append((successes + extra, total / (
                    search.screen_episodes + search.semifinal_episodes), i))
            episodes += len(pooled) * search.semifinal_episodes
            ranked = _ranked(pooled)
        best = ranked[:search.finalists]
        scores = trials.score([(candidates[i], final_seeds) for _, _, i in best],
                              "teacher search: final", progress)
    except BaseException:
        trials.close(terminate=True)
        raise
    trials.close()
    finals = [dict(plan=candidates[i], screen_successes=successes, screen_return=mean_return,
                   final_successes=final[0], final_return=final[1])
              for (successes, mean_return, i), final in zip(best, scores)]
    episodes += len(finals) * search.final_episodes
    env_steps = episodes * time_limit
    winner = max(finals, key=lambda f: (f["final_successes"], f["final_return"]))
    chosen = dict(plan=winner["plan"], finalists=finals, search=dataclasses.asdict(search))
    if horizon_env is not None:
        horizon = horizon_env.task.config.time_limit
        horizon_seeds = seeding.episode_seeds(seed + _SELECTION_SALT, 3,
                                              search.horizon_episodes)
        jobs = [(_closing(f["plan"], d), d) for f in finals for d in search.close_durations]
        trials = _Trials(horizon_env, horizon_factory, workers, journal)
        try:
            scores = trials.score([(plan, horizon_seeds) for plan, _ in jobs],
                                  f"teacher search: {horizon} steps", progress, retries)
            scored_at_horizon = [dict(plan=plan, close_duration=d, successes=successes,
                                      mean_return=mean_return)
                                 for (plan, d), (successes, mean_return) in zip(jobs, scores)]
            best = _ranked([(t["successes"], t["mean_return"], i)
                            for i, t in enumerate(scored_at_horizon)])[:search.confirmed]
            confirm_seeds = seeding.episode_seeds(seed + _SELECTION_SALT, 4,
                                                  search.confirm_episodes)
            more = trials.score([(scored_at_horizon[i]["plan"], confirm_seeds)
                                 for _, _, i in best],
                                f"teacher search: confirm at {horizon} steps", progress,
                                retries) if best else []
        except BaseException:
            trials.close(terminate=True)
            raise
        trials.close()
        n, m = search.horizon_episodes, search.confirm_episodes
        confirmed = [dict(scored_at_horizon[i], successes=successes + extra,
                          mean_return=(mean_return * n + extra_return * m) / (n + m),
                          episodes=n + m)
                     for (successes, mean_return, i), (extra, extra_return) in zip(best, more)]
        winner = _ranked([(t["successes"], t["mean_return"], k) for k, t in enumerate(
            confirmed or scored_at_horizon)])[0][2]
        chosen.update(plan=(confirmed or scored_at_horizon)[winner]["plan"],
                      horizon_trials=scored_at_horizon, confirm_trials=confirmed,
                      horizon=horizon, horizon_retries=retries)
        episodes += (len(jobs) * n + len(best) * m)
        env_steps += (len(jobs) * n + len(best) * m) * horizon
    chosen.update(episodes=episodes, env_steps=env_steps)
    return chosen


def make_plan(workdir: Optional[str], env, name: str, seed: int, progress: bool = True,
              search: Search = SEARCH, horizon_env=None, retries: int = 0,
              factory: Optional[Callable] = None, horizon_factory: Optional[Callable] = None,
              workers: int = 1):
    """The run's scripted plan: `default`, or the search's choice, read back from
    `workdir` where an earlier start chose it, else searched now (search_plan's
    arguments; the trials of a stopped search resumed from `workdir`) and kept there."""
    from synergy_suite.experts import plans
    check_name(name)
    if name == "default":
        return plans.RelocatePlan()
    path = None if workdir is None else os.path.join(workdir, FILE_NAME)
    bundle = env.task.action_space.bundle_fingerprint
    if path is not None and os.path.exists(path):
        try:
            with open(path) as f:
                chosen = json.load(f)
            plan = plan_from(chosen["plan"])
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
            raise TeacherError(f"{path} is not a readable teacher file ({e}); delete it "
                               "to search again") from e
        recorded = chosen.get(BUNDLE_KEY)
        if recorded is not None and recorded != bundle:
            raise TeacherError(
                f"{path} was chosen through the synergy bundle {recorded}, but the bundle "
                f"loaded now is {bundle}: its grasp synergy means another hand pose there. "
                "Pass --synergy_dir=<that bundle>, or use another --workdir to search again")
        return plan
    journal = TrialJournal(None if workdir is None else os.path.join(workdir, TRIALS_NAME),
                           bundle)
    chosen = search_plan(env, seed, search, horizon_env, retries, progress, factory,
                         horizon_factory, workers, journal)
    if bundle is not None:
        chosen[BUNDLE_KEY] = bundle
    if path is not None:
        os.makedirs(workdir, exist_ok=True)
        atomic_write(path, json.dumps(chosen, indent=1).encode())
    journal.remove()
    return plan_from(chosen["plan"])
