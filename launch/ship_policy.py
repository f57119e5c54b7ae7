"""Ship a finished run's policy inside the package (what eval.py --pretrained scores).

    python launch/ship_policy.py --workdir=runs/relocate_flashlight_synergy_seed0
"""

from absl import app, flags

import synergy_suite  # noqa: F401  picks MUJOCO_GL before dm_control loads
from synergy_suite import cli
from synergy_suite.agents.npg import shipped, training

_WORKDIR = flags.DEFINE_string("workdir", None, "The finished run's workdir.", required=True)


def main(argv):
    del argv
    try:
        folder = shipped.export(_WORKDIR.value)
    except (OSError, ValueError, training.CheckpointError) as e:
        raise app.UsageError(str(e)) from e
    print(f"shipped: {folder}")


if __name__ == "__main__":
    cli.run(main)
