"""Do the synthesized grasps still hold when the fingers are commanded to their angles?

    python launch/hold_check.py --objects=all --attempts=40 --out=results/hold_check.md

Why: the position servos hold an object only as hard as their targets lead the
fingers' angles, and a regressor of the held joint angles commands no lead.
For each object this replays the generation's first `--attempts` seeds; every
grasp that held through lift and shake is replayed once more with the fingers
commanded to the angles they had reached (`grasps.attempt(hold_with="angles")`).
The table says how many of the grasps survive that: what a perfect R(z) of the
joint angles could hold, against one of the finger commands (all of them).
"""

import synergy_suite  # noqa: F401  first: picks MUJOCO_GL before dm_control loads
from absl import app, flags
from tqdm import tqdm

from synergy_suite import cli, fileio
from synergy_suite.data import grasps, set_back, synthesis
from synergy_suite.models import decoder
from synergy_suite.tasks import objects

_OBJECTS = flags.DEFINE_string("objects", "all", "'all' or a comma list of objects.")
_ATTEMPTS = flags.DEFINE_integer("attempts", 40, "Generation seeds replayed per object.",
                                 lower_bound=1)
_OUT = flags.DEFINE_string("out", "", "Markdown table to write (atomically, after each "
                           "object); empty: print only.")


def check_object(name: str, attempts: int) -> dict:
    """Kept grasps of the first `attempts` seeds, and how many hold with the angles."""
    env, mesh = synthesis.attempt_environment(name)
    band = set_back.recorded_band(decoder.default_bundle_dir(name))
    if band is None:
        raise app.UsageError(f"{name}: its synergy bundle records no set-back band")
    sampler = set_back.sampler(band)
    config = synthesis.GenerationConfig()
    kept = held_by_angles = 0
    for i in tqdm(range(attempts), desc=name, leave=False):
        seed = synthesis.attempt_seed(config, i)
        if grasps.attempt(env, seed, sampler, mesh=mesh) is None:
            continue
        kept += 1
        held_by_angles += grasps.attempt(env, seed, sampler, mesh=mesh,
                                         hold_with="angles") is not None
    return dict(object=name, attempts=attempts, kept=kept, held_by_angles=held_by_angles)


def table(rows) -> str:
    lines = ["| object | attempts | kept (fingers hold their commands) | "
             "still held with the fingers commanded to their angles | % |",
             "|---|---|---|---|---|"]
    for r in rows:
        share = 100.0 * r["held_by_angles"] / r["kept"] if r["kept"] else float("nan")
        lines.append(f"| {r['object']} | {r['attempts']} | {r['kept']} | "
                     f"{r['held_by_angles']} | {share:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv):
    del argv
    try:
        names = objects.parse_names(_OBJECTS.value)
    except ValueError as e:
        raise app.UsageError(str(e)) from e
    rows = []
    for name in tqdm(names, desc="objects"):
        rows.append(check_object(name, _ATTEMPTS.value))
        if _OUT.value:
            fileio.atomic_write(_OUT.value, table(rows).encode())
    print(table(rows))


if __name__ == "__main__":
    cli.run(main)
