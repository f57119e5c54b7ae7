"""The settings of the synergy models' training, apart from the code that trains.

Plain frozen dataclasses with no JAX import: the on-demand builder hashes them
into its cache key, and the command lines that only look a cached space up
(eval.py) or refuse a bad flag should not pay JAX's and diffrax's import.
`models.training` and `models.cnf` re-export them.
"""

import dataclasses


@dataclasses.dataclass(frozen=True)
class SolverConfig:
    rtol: float = 1e-5  # PointFlow's tolerances
    atol: float = 1e-5
    max_steps: int = 4096
    trace: str = "exact"  # or "hutchinson"


OBJECTIVES = ("flow_matching", "likelihood")


@dataclasses.dataclass(frozen=True)
class CNFTrainConfig:
    z_dim: int = 4
    objective: str = "flow_matching"
    iterations: int = 600
    batch_clouds: int = 8
    encoder_points: int = 1024  # subsampled per cloud and step; evaluation uses all
    field_points: int = 512  # per cloud and step, for the objective
    learning_rate: float = 1e-3
    warmup: int = 50
    penalty_weight: float = 1e-3  # PointNet's feature-transform regularizer
    # Training solves of the likelihood objective use looser tolerances than
    # PointFlow's 1e-5: each step solves 8 x 512 points with the trace.
    train_solver: SolverConfig = SolverConfig(rtol=1e-3, atol=1e-3)
    checkpoint_every: int = 100
    seed: int = 0

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if self.z_dim < 1 or self.iterations < 1 or self.batch_clouds < 1:
            raise ValueError("z_dim, iterations and batch_clouds must be positive")


@dataclasses.dataclass(frozen=True)
class RegressorTrainConfig:
    iterations: int = 3000
    batch_size: int = 256
    learning_rate: float = 3e-4  # the paper's
    seed: int = 0
    # Four hidden layers as the paper's, 64 wide where it has 256: the policy decodes
    # R(z) every step in NumPy, and 256-wide layers made that a third of an env step
    # (their 1.5 MB of weights leave the cache) for no gain in the held-out error.
    hidden: tuple = (64, 64, 64, 64)

    def __post_init__(self):
        if not self.hidden or any(int(w) < 1 for w in self.hidden):
            raise ValueError(f"regressor hidden widths must be positive, got {self.hidden}")
