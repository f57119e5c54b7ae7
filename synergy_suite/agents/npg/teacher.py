"""The scripted teacher of a run: which plan labels its demonstrations and DAgger rounds.

Why a choice: one fixed plan teaches each action space only as well as that
plan can act in it; its z = 0 grasp holds the camera, hammer and flashlight in
no episode. The `selected` teacher picks by trial, per run, among
- geometries: the default plan, and the grasp-aligned one (hand turned to
  the object's yaw and set back as in the grasp data); in the spaces that
  cannot open the hand (synergy, pca), each also with the wrist raised while
  approaching;
- for the synergy spaces, the grasp synergy the fingers close to (a grid of
  `levels` per coordinate).
1. screen: every candidate runs `screen_episodes` episodes;
2. final: the `finalists` best run `final_episodes` fresh episodes each; the
   most successful (then the highest mean return) teaches.
Every episode is seeded from the run's seed, so the choice is deterministic;
it is kept in the workdir (`teacher.json`) with the env steps it cost.
The `compensated` teacher chooses the same way among plans whose arm feeds its
gravity forward (no sag: the object arrives in time to count), each also
aiming deeper for thin objects, with a semifinal round and more finalists and
final episodes.
The `lookahead` teacher runs the compensated trials and keeps all finalists: per
episode it simulates them in rank order from the episode's initial state and
follows the first that succeeds (tasks/scripted_lookahead.py).
The `binned` teacher runs the compensated trials, then a bin round: every
finalist plays `YawBinning.episodes` fresh episodes, and each yaw bin of the
object's initial pose gets the finalist that won most of its episodes there
(tasks/scripted_binned.py). The `reranked` teacher plays the same round with
one bin: the finalist that won most of its episodes teaches every episode,
chosen on 96 episodes instead of the final's 24 (the final's winner is often
not the best finalist). The `turned` teacher is the reranked one whose trials
also try the grasp-aligned geometry turned level (the palm turned about the
vertical with WRJ1's help, set back towards the arm), at the grasp-aligned
set-back and 2 cm nearer: it reaches the long objects at turns ARRy alone cannot.
"""

import dataclasses
import itertools
import json
import os
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from tqdm import tqdm

from synergy_suite.agents.npg import acting
from synergy_suite.fileio import atomic_write

TEACHERS = ("default", "selected", "compensated", "lookahead", "binned", "reranked",
            "turned")
HELP = ("Scripted plan of the demonstrations and DAgger labels: default; selected (per "
        "run, by trial: the default or the grasp-aligned geometry and, in synergy spaces, "
        "the grasp synergy); or compensated (selected among arms that feed their gravity "
        "forward, also aiming 2 cm deeper); or lookahead (the compensated finalists, "
        "one per episode: the first whose simulation from the episode's start succeeds); "
        "or binned (the compensated finalists, one per yaw bin of the object's initial "
        "pose: the one that won most trial episodes in that bin); or reranked (the "
        "compensated finalist that won most of 96 further episodes); or turned (reranked, "
        "with the grasp-aligned geometry also turned level among the trials).")
FILE_NAME = "teacher.json"
_SELECTION_SALT = 7_331  # selection episodes differ from demonstrations and training


class TeacherError(ValueError):
    """A teacher file in a workdir that cannot be used; names the file."""


@dataclasses.dataclass(frozen=True)
class GraspSelection:
    levels: Tuple[float, ...] = (-1.0, 0.0, 1.0)
    approach_wrist: float = -0.5  # rad, the wrist-up geometries (synergy and pca)
    screen_episodes: int = 2
    finalists: int = 5
    final_episodes: int = 12
    # An optional round between screen and final: the `semifinalists` best run
    # `semifinal_episodes` more, and the finalists are the best on all their
    # episodes (two screen episodes cannot tell 30 % from 60 %). 0: no round.
    semifinalists: int = 0
    semifinal_episodes: int = 6
    gravity_compensation: bool = False  # of every candidate's arm
    grasp_depths: Tuple[float, ...] = (0.0,)  # m below the grasp centre; one geometry each
    # Also the grasp-aligned geometry turned level (RelocatePlan.level_turn, wrist_turn,
    # world_set_back), at its set-back and `level_near` m nearer: two geometries more.
    level_turns: bool = False
    level_near: float = 0.02

    def __post_init__(self):
        if (len(self.levels) < 1 or self.screen_episodes < 1 or self.finalists < 1
                or self.final_episodes < 1):
            raise ValueError("grasp selection needs levels and at least one screen "
                             "episode, finalist and final episode")
        if self.semifinalists < 0 or (self.semifinalists and self.semifinal_episodes < 1):
            raise ValueError("semifinalists must be >= 0, and a semifinal needs episodes; "
                             f"got {self.semifinalists} x {self.semifinal_episodes}")
        if not all(-1.0 <= v <= 1.0 for v in self.levels):
            raise ValueError(f"levels must lie in [-1, 1], got {self.levels}")
        if len(self.grasp_depths) < 1 or not all(0.0 <= d < 0.1 for d in self.grasp_depths):
            raise ValueError(f"grasp_depths must lie in [0, 0.1) m, got {self.grasp_depths}")
        if not 0.0 < self.level_near < 0.1:
            raise ValueError(f"level_near must lie in (0, 0.1) m, got {self.level_near}")


# The trials each teacher runs (`default` runs none).
SELECTIONS = {
    "selected": GraspSelection(),
    "compensated": GraspSelection(gravity_compensation=True, grasp_depths=(0.0, 0.02),
                                  semifinalists=32, finalists=8, final_episodes=24),
}
SELECTIONS["lookahead"] = SELECTIONS["compensated"]  # the same trials, every finalist kept
SELECTIONS["binned"] = SELECTIONS["compensated"]  # the same trials, then a bin round
SELECTIONS["reranked"] = SELECTIONS["compensated"]
SELECTIONS["turned"] = dataclasses.replace(SELECTIONS["compensated"], level_turns=True)


@dataclasses.dataclass(frozen=True)
class YawBinning:
    """The bin round of the `binned` and `reranked` teachers: `episodes` per
    finalist, `bins` equal sectors of the object's initial yaw (8: 45 degrees each;
    1: one plan for every episode)."""
    episodes: int = 96
    bins: int = 8

    def __post_init__(self):
        if self.episodes < 1 or self.bins < 1:
            raise ValueError(f"a bin round needs episodes and bins, got {self.episodes} "
                             f"episodes and {self.bins} bins")


# The bin round each teacher plays after its trials (the others play none).
BINNINGS = {"binned": YawBinning(), "reranked": YawBinning(bins=1),
            "turned": YawBinning(bins=1)}
RERANKING = ("reranked", "turned")  # one plan for every episode: the bin round's best


def check_name(name: str) -> str:
    if name not in TEACHERS:
        raise ValueError(f"unknown teacher {name!r}; known: {', '.join(TEACHERS)}")
    return name


def _episodes(env, plan, seeds: Sequence[int]) -> List[Tuple[float, bool, float]]:
    """(object's initial yaw, success, return) of each episode of the scripted plan."""
    from synergy_suite.tasks import scripted_policy
    policy = scripted_policy.ScriptedRelocatePolicy(env, plan)
    episodes = []
    for seed in seeds:
        acting.seed_environment(env, seed)
        timestep, total = env.reset(), 0.0
        yaw = scripted_policy.object_yaw(env.task.prop.get_pose(env.physics)[1])
        while not timestep.last():
            timestep = env.step(policy(timestep))
            total += timestep.reward
        episodes.append((yaw, bool(env.task.episode_success), total))
    return episodes


def _score(env, plan, seeds: Sequence[int]) -> Tuple[int, float]:
    """(successes, mean return) of the scripted plan on these episodes."""
    episodes = _episodes(env, plan, seeds)
    return sum(e[1] for e in episodes), sum(e[2] for e in episodes) / len(seeds)


def candidate_plans(env, selection: GraspSelection = GraspSelection()) -> List[Dict]:
    """Every (geometry, grasp synergy) the selection tries, as plan keyword arguments."""
    from synergy_suite.tasks import scripted_policy
    space = env.task.action_space
    if space.name == "joints":
        grid = [None]  # the scripted power grasp: nothing to choose
    else:
        size = scripted_policy.grasp_synergy_size(space)
        grid = [tuple(p) for p in itertools.product(selection.levels, repeat=size)]
    object_name = env.task.prop.mjcf_model.model
    arm = dict(gravity_compensation=True) if selection.gravity_compensation else {}
    aligned = scripted_policy.RelocatePlan.grasp_aligned(object_name, **arm)
    geometries = {"default": scripted_policy.RelocatePlan(**arm), "grasp_aligned": aligned}
    if selection.level_turns:
        level = dataclasses.replace(aligned, level_turn=True, wrist_turn=True,
                                    world_set_back=True)
        geometries["grasp_aligned_level"] = level
        geometries["grasp_aligned_level_near"] = dataclasses.replace(
            level, set_back=max(0.0, level.set_back - selection.level_near))
    if space.name in ("synergy", "pca"):  # no open hand: also approach with the wrist up
        geometries.update({f"{g}_wrist_up": dataclasses.replace(
            plan, approach_wrist=selection.approach_wrist)
            for g, plan in list(geometries.items())})
    if selection.grasp_depths != (0.0,):
        geometries = {f"{g}_depth{depth * 100:g}cm" if depth else g:
                      dataclasses.replace(plan, grasp_depth=depth)
                      for g, plan in geometries.items() for depth in selection.grasp_depths}
    return [dict(dataclasses.asdict(plan), grasp_synergy=synergy, geometry=g)
            for g, plan in geometries.items() for synergy in grid]


def find_candidate(env, selection: GraspSelection, geometry: str,
                   grasp_synergy: Optional[Sequence[float]]) -> Dict:
    """The candidate of `selection` with this geometry and grasp synergy, as
    candidate_plans gives it: rebuilds a chosen plan from its name where the trial
    workdir that chose it is gone."""
    wanted = None if grasp_synergy is None else tuple(float(v) for v in grasp_synergy)
    candidates = candidate_plans(env, selection)
    for candidate in candidates:
        if candidate["geometry"] == geometry and candidate["grasp_synergy"] == wanted:
            return candidate
    known = sorted({c["geometry"] for c in candidates})
    raise ValueError(f"no candidate {geometry!r} with grasp synergy {wanted} among this "
                     f"selection's; its geometries: {', '.join(known)}")


def plan_from(candidate: Dict):
    """The RelocatePlan of a candidate (as candidate_plans or teacher.json hold it)."""
    from synergy_suite.tasks import scripted_policy
    fields = {k: v for k, v in candidate.items() if k != "geometry"}
    if fields.get("grasp_synergy") is not None:
        fields["grasp_synergy"] = tuple(float(v) for v in fields["grasp_synergy"])
    return scripted_policy.RelocatePlan(**fields)


def select_plan(env, seed: int, selection: GraspSelection = GraspSelection(),
                progress: bool = True) -> Dict[str, object]:
    """The candidate plan that succeeds most often on `env`, and the trials."""
    from synergy_suite.tasks import scripted_policy
    candidates = candidate_plans(env, selection)
    screen_seeds = acting.episode_seeds(seed + _SELECTION_SALT, 0, selection.screen_episodes)
    final_seeds = acting.episode_seeds(seed + _SELECTION_SALT, 1, selection.final_episodes)
    screened: List[Tuple[int, float, int]] = []
    for i, candidate in enumerate(tqdm(candidates, desc="teacher trials", unit="plan",
                                       disable=not progress)):
        screened.append((*_score(env, plan_from(candidate), screen_seeds), i))
    screened.sort(key=lambda t: (-t[0], -t[1], t[2]))  # ties: the candidate order
    semifinal = {}
    if selection.semifinalists:  # more episodes for the best screened, ranked on all
        semifinal_seeds = acting.episode_seeds(seed + _SELECTION_SALT, 2,
                                               selection.semifinal_episodes)
        pooled = []
        for successes, mean_return, i in screened[:selection.semifinalists]:
            semifinal[i] = _score(env, plan_from(candidates[i]), semifinal_seeds)
            total = (mean_return * selection.screen_episodes
                     + semifinal[i][1] * selection.semifinal_episodes)
            pooled.append((successes + semifinal[i][0], total / (
                selection.screen_episodes + selection.semifinal_episodes), i))
        screened = sorted(pooled, key=lambda t: (-t[0], -t[1], t[2]))
    finals = []  # screen_successes / _return: over the semifinal's episodes too, if any
    for successes, mean_return, i in screened[:selection.finalists]:
        final = _score(env, plan_from(candidates[i]), final_seeds)
        finals.append(dict(plan=candidates[i], screen_successes=successes,
                           screen_return=mean_return, final_successes=final[0],
                           final_return=final[1]))
    best = max(finals, key=lambda f: (f["final_successes"], f["final_return"]))
    episodes = (len(candidates) * selection.screen_episodes
                + len(semifinal) * selection.semifinal_episodes
                + len(finals) * selection.final_episodes)
    return dict(plan=best["plan"], finalists=finals, episodes=episodes,
                env_steps=episodes * env.task.config.time_limit,
                selection=dataclasses.asdict(selection))


def bin_finalists(env, seed: int, chosen: Dict, binning: YawBinning = YawBinning(),
                  progress: bool = True) -> Dict[str, object]:
    """The bin round: which ranked finalist (an index into ranked_finalists)
    teaches each yaw bin, with every finalist's successes per bin and the cost.

    A bin goes to the finalist with the most successes there, then the highest
    return there, then the better rank; a bin no episode fell in, to the finalist
    best over the whole round. All finalists play the same episodes.
    """
    from synergy_suite.tasks import scripted_binned
    plans = ranked_finalists(chosen)
    seeds = acting.episode_seeds(seed + _SELECTION_SALT, 3, binning.episodes)
    counts = np.zeros(binning.bins, np.int64)
    successes = np.zeros((len(plans), binning.bins), np.int64)
    returns = np.zeros((len(plans), binning.bins))
    for j, candidate in enumerate(tqdm(plans, desc="teacher bin round", unit="plan",
                                       disable=not progress)):
        for yaw, success, total in _episodes(env, plan_from(candidate), seeds):
            k = scripted_binned.yaw_bin(yaw, binning.bins)
            counts[k] += j == 0
            successes[j, k] += success
            returns[j, k] += total

    def best(k=None):
        columns = slice(None) if k is None else k
        return min(range(len(plans)), key=lambda j: (
            -successes[j, columns].sum(), -returns[j, columns].sum(), j))

    choice = [best(k) if counts[k] else best() for k in range(binning.bins)]
    episodes = len(plans) * binning.episodes
    return dict(choice=choice, overall=best(), episodes_per_bin=counts.tolist(),
                successes=successes.tolist(), episodes=episodes,
                env_steps=episodes * env.task.config.time_limit,
                binning=dataclasses.asdict(binning))


def ranked_finalists(chosen: Dict) -> List[Dict]:
    """The finalists of a selection, best first (final successes, then return)."""
    return [f["plan"] for f in sorted(chosen["finalists"], key=lambda f: (
        -f["final_successes"], -f["final_return"]))]


def _plan_of(name: str, chosen: Dict):
    if name == "lookahead":
        from synergy_suite.tasks import scripted_lookahead
        return scripted_lookahead.PlanSequence(
            tuple(plan_from(c) for c in ranked_finalists(chosen)))
    if name in RERANKING:
        return plan_from(ranked_finalists(chosen)[int(chosen["yaw_bins"]["overall"])])
    if name == "binned":
        from synergy_suite.tasks import scripted_binned
        return scripted_binned.YawBinnedPlan(
            tuple(plan_from(c) for c in ranked_finalists(chosen)),
            tuple(int(c) for c in chosen["yaw_bins"]["choice"]))
    return plan_from(chosen["plan"])


def make_plan(workdir: Optional[str], env, name: str, seed: int, progress: bool = True,
              selection: Optional[GraspSelection] = None,
              binning: Optional[YawBinning] = None):
    """The run's scripted plan: `default`, or one chosen by trial (`selection`,
    default: the teacher's own, SELECTIONS), read back from `workdir` where an
    earlier start chose it; for `lookahead`, the PlanSequence of all finalists;
    for `binned`, the YawBinnedPlan of the bin round (`binning`, default: the
    teacher's own, BINNINGS); for `reranked` and `turned`, the bin round's best
    finalist.

    The trials are saved before the bin round, so a crash in it keeps them.
    """
    from synergy_suite.tasks import scripted_policy  # physics side only
    check_name(name)
    if name == "default":
        return scripted_policy.RelocatePlan()
    path = None if workdir is None else os.path.join(workdir, FILE_NAME)

    def save(chosen):
        if path is not None:
            os.makedirs(workdir, exist_ok=True)
            atomic_write(path, json.dumps(chosen, indent=1).encode())

    def unreadable(error):
        return TeacherError(f"{path} is not a readable teacher file ({error}); delete it "
                            "to choose the plan again")

    chosen = None
    if path is not None and os.path.exists(path):
        try:
            with open(path) as f:
                chosen = json.load(f)
            if name in BINNINGS:
                ranked_finalists(chosen)  # the bin round needs them
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
            raise unreadable(e) from e
    if chosen is None:
        chosen = select_plan(env, seed, SELECTIONS[name] if selection is None else selection,
                             progress=progress)
        save(chosen)
    if name in BINNINGS and "yaw_bins" not in chosen:
        chosen["yaw_bins"] = bin_finalists(env, seed, chosen, binning or BINNINGS[name],
                                           progress=progress)
        chosen["episodes"] += chosen["yaw_bins"]["episodes"]
        chosen["env_steps"] += chosen["yaw_bins"]["env_steps"]
        save(chosen)
    try:
        return _plan_of(name, chosen)
    except (ValueError, KeyError, TypeError, AttributeError) as e:
        raise unreadable(e) from e
