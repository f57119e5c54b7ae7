"""NPG hyper-parameters (mjrl's, the paper's policy size), run configs and the recipes."""

import dataclasses
from typing import Optional, Tuple

from synergy_suite.experts import search as teacher


def layer_widths(values) -> Tuple[int, ...]:
    """Hidden-layer widths from strings (a flag's list), e.g. ["64", "64"]."""
    try:
        return tuple(int(v) for v in values)
    except (TypeError, ValueError) as e:
        raise ValueError(f"layer widths must be integers, got {values}") from e


@dataclasses.dataclass(frozen=True)
class NPGConfig:
    """The learning algorithm. Defaults follow mjrl's NPG as used by DAPG."""
    policy_hidden: Tuple[int, ...] = (64, 64)  # tanh (the paper)
    init_log_std: float = 0.0
    # The floor of the log-std (mjrl: -3). A policy started below it would be lifted
    # to it by the first update, so the init must not lie below the floor.
    min_log_std: float = -3.0
    last_layer_scale: float = 1e-2
    value_hidden: Tuple[int, ...] = (128, 128)  # ReLU, as mjrl's baseline
    value_learning_rate: float = 1e-3
    value_batch_size: int = 64
    value_epochs: int = 2
    discount: float = 0.995
    gae_lambda: float = 0.97
    step_size: float = 0.05  # delta, the KL radius of Eq. 8
    cg_iterations: int = 10
    cg_damping: float = 1e-4
    cg_tolerance: float = 1e-10
    observation_clip: float = 10.0  # after normalization
    # Demonstrations (used only where TrainConfig.demo_episodes > 0), DAPG's values:
    # behaviour cloning, then demonstrated actions in the gradient with the advantage
    # lambda0 * lambda1^iteration (in units of the whitened advantages).
    bc_epochs: int = 5
    bc_batch_size: int = 32
    bc_learning_rate: float = 1e-3
    demo_lambda0: float = 1e-2
    demo_lambda1: float = 0.95
    demo_min_weight: float = 1e-6  # below this the demonstrations are dropped (cost)

    def __post_init__(self):
        if not self.step_size > 0:
            raise ValueError(f"step_size must be positive, got {self.step_size}")
        if not self.policy_hidden or not all(
                isinstance(h, int) and h > 0 for h in self.policy_hidden):
            raise ValueError("policy_hidden must be one or more positive layer widths, got "
                             f"{self.policy_hidden}")
        if self.init_log_std < self.min_log_std:
            raise ValueError(f"init_log_std {self.init_log_std} lies below the floor "
                             f"min_log_std {self.min_log_std}: the first update would lift "
                             "it there; lower min_log_std too")
        if not 0 < self.discount <= 1 or not 0 <= self.gae_lambda <= 1:
            raise ValueError("discount must be in (0, 1] and gae_lambda in [0, 1]")
        if self.bc_epochs < 1 or self.bc_batch_size < 1 or not self.bc_learning_rate > 0:
            raise ValueError("bc_epochs and bc_batch_size must be >= 1 and "
                             "bc_learning_rate positive")
        if self.demo_lambda0 < 0 or not 0 < self.demo_lambda1 <= 1:
            raise ValueError("demo_lambda0 must be >= 0 and demo_lambda1 in (0, 1]")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run: what to train on and for how long."""
    task: str = "relocate_flashlight"
    # A user's mesh (tasks.MeshObject, picklable: each actor builds its own prop); the
    # task is then its `task_name`. None: `task` is a registered task.
    mesh: Optional[object] = None
    # A synergy space (the paper's method), with the grip that opens the hand to approach
    # and squeezes it to hold; "synergy" is the paper's own, "joints" its standard DRL.
    action_space: str = "synergy_grip"
    synergy_dir: str = ""  # "" = the shipped synergy bundles
    seed: int = 0
    iterations: int = 1000
    episodes_per_iteration: int = 80
    time_limit: int = 200
    num_actors: int = 2
    executor: str = "process"  # local | process | ray
    ray_address: str = ""
    eval_every: int = 25
    eval_episodes: int = 100
    checkpoint_every: int = 5
    # 0: from scratch (the paper). N > 0: N scripted demonstrations in the run's action
    # space, for behaviour cloning and DAPG's augmented gradient (our extension).
    demo_episodes: int = 0
    # The observation `time_fraction` (steps / time_limit), off in the paper. The
    # scripted plan is timed by its step counter: a clone of it needs the time.
    observe_time: bool = False
    # The steps time_fraction counts over (RelocateConfig.clock_steps); 0: time_limit.
    clock_steps: int = 0
    contact_cone: str = "pyramidal"  # MuJoCo's friction cone (RelocateConfig.contact_cone)
    # The physics scene (RelocateConfig.physics): `fast`, or DAPG's `dapg`. Runs saved
    # before the field existed ran in `dapg` and load as such (training.config_from_dict).
    physics: str = "fast"
    # The scripted plan of the demonstrations and of a residual policy: `default`, or
    # `search`, chosen by trial on the run's own tuning episodes (experts/search.py).
    teacher: str = "default"
    # The teacher search's episodes and finalists, as a share of experts.search.SEARCH's.
    search_budget: float = 1.0
    # The policy's action is added to the teacher's plan's (experts/residual.py), and
    # the policy starts at zero (its last layer zeroed): it starts as the teacher, and
    # NPG improves the teacher, not its clone. Without demonstrations.
    residual: bool = False
    # The last stage: the final policy scored at this horizon (0: no such stage), with
    # a residual's plan re-grasping up to final_retries times (RelocatePlan.retries; a
    # policy acting alone has no plan to re-grasp),
    # on final_episodes seeded episodes of their own. Why: the paper scores at 1000
    # steps, and a plan that may try again after a grasp that does not lift needs that
    # time; training stays at time_limit, where NPG's samples are cheap.
    final_time_limit: int = 0
    final_retries: int = 0
    final_episodes: int = 100
    # A residual run's choice before its final evaluation (0: none; a run with no
    # residual or no final evaluation makes none): the trained policy
    # and its plan alone (the zero residual) on this many episodes of their own at the
    # final horizon; the plan replaces the policy where it relocates more often. Why:
    # NPG's updates at time_limit can lower a teacher that re-grasps at the final horizon.
    select_episodes: int = 0
    # A start-state curriculum (agents/npg/curriculum.py) with this many stages (0:
    # none): episodes start from snapshots of the teacher's successful episodes
    # (curriculum_episodes of them, a snapshot every curriculum_every steps), late ones
    # first, earlier each time training success reaches curriculum_threshold.
    curriculum_stages: int = 0
    curriculum_threshold: float = 0.5
    curriculum_episodes: int = 50
    curriculum_every: int = 5
    # The policy's action is added to the command in force, which it observes
    # (tasks/incremental.py): a zero action holds the hand, and a grip, as they are.
    incremental: bool = False
    npg: NPGConfig = NPGConfig()

    def __post_init__(self):
        for name in ("iterations", "episodes_per_iteration", "time_limit", "num_actors",
                     "eval_every", "eval_episodes", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.demo_episodes < 0:
            raise ValueError(f"demo_episodes must be >= 0, got {self.demo_episodes}")
        if self.clock_steps < 0:
            raise ValueError(f"clock_steps must be >= 0 (0: time_limit), got {self.clock_steps}")
        from synergy_suite.tasks import relocate  # physics side, only for its names
        relocate.check_contact_cone(self.contact_cone)
        from synergy_suite.tasks import physics
        physics.get(self.physics)
        teacher.check_name(self.teacher)
        teacher.SEARCH.scaled(self.search_budget)  # refuses a budget that is not positive
        if self.mesh is not None and self.task != self.mesh.task_name:
            raise ValueError(f"a mesh run's task is its mesh's, {self.mesh.task_name!r}; "
                             f"got {self.task!r}")
        if self.residual and self.demo_episodes:
            raise ValueError(
                "a residual policy starts as its teacher: it takes no demonstrations "
                f"(they would teach it the residual zero); got demo_episodes="
                f"{self.demo_episodes}")
        if self.final_time_limit < 0 or self.final_retries < 0 or self.final_episodes < 1:
            raise ValueError("final_time_limit and final_retries must be >= 0 and "
                             f"final_episodes >= 1, got {self.final_time_limit}, "
                             f"{self.final_retries}, {self.final_episodes}")
        if self.select_episodes < 0:
            raise ValueError(f"select_episodes must be >= 0, got {self.select_episodes}")
        if self.curriculum_stages:
            if self.curriculum_stages < 2:
                raise ValueError(f"curriculum_stages must be 0 (none) or at least 2, got "
                                 f"{self.curriculum_stages}")
            if self.residual:
                raise ValueError("a curriculum trains a policy that acts alone: it cannot "
                                 "be a residual on the teacher's plan")
            if not 0 < self.curriculum_threshold <= 1:
                raise ValueError(f"curriculum_threshold must be in (0, 1], got "
                                 f"{self.curriculum_threshold}")
            if self.curriculum_episodes < 1 or self.curriculum_every < 1:
                raise ValueError("curriculum_episodes and curriculum_every must be >= 1")
        if self.incremental and (self.residual or self.demo_episodes):
            raise ValueError("an incremental policy moves its own last command: it cannot "
                             "be a residual on a plan, nor clone a plan's absolute actions")
        if self.executor not in ("local", "process", "ray"):
            raise ValueError(f"executor must be local, process or ray, got {self.executor!r}")

    def resumable_with(self, other: "TrainConfig"):
        """Fields that must match to continue a run (iterations may grow)."""
        mine, theirs = dataclasses.asdict(self), dataclasses.asdict(other)
        ignored = {"iterations", "num_actors", "executor", "ray_address", "eval_every",
                   "eval_episodes", "checkpoint_every", "final_time_limit", "final_retries",
                   "final_episodes", "select_episodes"}
        return {k: (mine[k], theirs[k]) for k in mine
                if k not in ignored and mine[k] != theirs[k]}


# Recipes: every setting of a run but its task, action space and seed. Flags override
# fields; `npg` holds NPGConfig fields. No recipe names an object: each chooses what
# differs between objects by trial (the teacher's plan, on its own seeds).
RECIPES = {
    # The default: a residual policy (it starts as its teacher and NPG corrects it) on
    # the plan the teacher search chooses by trial, in elliptic friction cones,
    # trained at DAPG's 200 steps and scored at the paper's 1000 with 6 re-grasps;
    # the plan alone replaces the policy where it does better on 50 episodes of its own.
    "residual": dict(teacher="search", residual=True, observe_time=True,
                     contact_cone="elliptic", iterations=50, episodes_per_iteration=40,
                     time_limit=200, eval_every=25, final_time_limit=1000,
                     final_retries=6, select_episodes=50,
                     npg=dict(init_log_std=-3.5, min_log_std=-4.0)),
    # The paper's method, NPG from scratch, sized for about an hour on 2 cores.
    "scratch": dict(iterations=1000, episodes_per_iteration=80, time_limit=200),
    # The same at the paper's budget (section 2.4.2): 5000 x 200 episodes x 1000 steps.
    "paper": dict(iterations=5000, episodes_per_iteration=200, time_limit=1000),
    # DAPG: behaviour cloning on scripted demonstrations, then NPG with their
    # augmented gradient.
    "dapg": dict(demo_episodes=100, teacher="search", iterations=1000, episodes_per_iteration=80,
                 time_limit=200, npg=dict(init_log_std=-1.0)),
    # A policy that acts alone, trained from start states along the searched teacher's
    # successful episodes, late to early (agents/npg/curriculum.py); 4 M NPG steps,
    # scored at the paper's 1000 steps from the task's own initial states. Incremental
    # commands, so that a fresh policy holds a start in the hand; a narrow exploration
    # noise, since incremental commands add it up along the episode.
    "curriculum": dict(teacher="search", curriculum_stages=6, observe_time=False,
                       incremental=True,
                       contact_cone="elliptic", iterations=500, episodes_per_iteration=40,
                       time_limit=200, eval_every=25, final_time_limit=1000,
                       npg=dict(init_log_std=-4.5, min_log_std=-5.5)),
}
DEFAULT_RECIPE = "residual"


def recipe_config(name: str, **overrides) -> TrainConfig:
    """The TrainConfig of recipe `name`, with `overrides` (TrainConfig fields; `npg`: a
    dict of NPGConfig fields) replacing its values; None values are ignored."""
    if name not in RECIPES:
        raise ValueError(f"unknown recipe {name!r}; known: {', '.join(RECIPES)}")
    fields = dict(RECIPES[name])
    npg = dict(fields.pop("npg", {}))
    npg.update({k: v for k, v in overrides.pop("npg", {}).items() if v is not None})
    fields.update({k: v for k, v in overrides.items() if v is not None})
    return TrainConfig(npg=NPGConfig(**npg), **fields)
