"""Ship a finished run's policy inside the package (what eval.py --pretrained scores).

    python launch/ship_policy.py --workdir=runs/relocate_flashlight_synergy_grip_seed0
    python launch/ship_policy.py --recheck=relocate_lightbulb_synergy_grip   # or --recheck=all

--recheck re-records a shipped policy's check (its first final-evaluation episodes,
replayed) after a change that moves its rollouts' arithmetic on purpose.
"""

from absl import app, flags

import synergy_suite  # noqa: F401  picks MUJOCO_GL before dm_control loads
from synergy_suite import cli
from synergy_suite.agents.npg import shipped, training

_WORKDIR = flags.DEFINE_string("workdir", None, "The finished run's workdir.")
_RECHECK = flags.DEFINE_string("recheck", None, "A shipped policy's name "
                               "(<task>_<action space>), or 'all': re-record its check.")


def main(argv):
    del argv
    if (_WORKDIR.value is None) == (_RECHECK.value is None):
        raise app.UsageError("give exactly one of --workdir and --recheck")
    try:
        if _WORKDIR.value is not None:
            print(f"shipped: {shipped.export(_WORKDIR.value)}")
            return
        names = shipped.available() if _RECHECK.value == "all" else [_RECHECK.value]
        for i, name in enumerate(names):
            result = shipped.recheck(name)
            print(f"[{i + 1}/{len(names)}] {name}: successes {result['successes']}, "
                  f"returns {[round(r, 1) for r in result['returns']]}", flush=True)
    except (OSError, ValueError, training.CheckpointError) as e:
        raise app.UsageError(str(e)) from e


if __name__ == "__main__":
    cli.run(main)
