"""Per-episode seeds: the same episodes whatever runs them, in whatever order.

Every sampler of episodes (NPG's actors, the teacher search, evaluations) seeds an
environment's next reset from (run seed, round, index), so results do not depend
on how many workers ran or which finished first.
"""

from typing import List

import numpy as np


def episode_seeds(run_seed: int, iteration: int, count: int) -> List[int]:
    """`count` episode seeds from (run seed, iteration), one per index."""
    sequence = np.random.SeedSequence([run_seed, iteration])
    return [int(s.generate_state(1)[0]) for s in sequence.spawn(count)]


def seed_environment(env, seed: int):
    """Make the next reset of a composer (or test) environment depend on `seed` only."""
    random_state = getattr(env, "random_state", None)
    if random_state is None:
        raise TypeError(f"{type(env).__name__} has no random_state to seed per episode")
    random_state.seed(seed % 2 ** 32)
