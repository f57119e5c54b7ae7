"""Each object's set-back band, chosen by a pilot of grasp attempts.

Why: where the grasp point sits behind the object's centre (towards the arm)
decides whether the fingertips land on the object at all, and no one band
suits every shape: a flat object wants the palm further back than a tall one.
So the band is chosen by trial for any object, built in or a user's mesh:
`attempts` pilot attempts in each candidate band (the rest of the sampler as
it is), on seeds of their own that no dataset uses; the band that kept the
most grasps wins (ties: the earlier band). The choice is kept beside the
object's grasp chunks (`set_back.json`) with every band's count.
"""

import dataclasses
import json
import pathlib
from typing import Dict, List, Sequence, Tuple

from synergy_suite import fileio
from synergy_suite.data import grasps

FILE_NAME = "set_back.json"
_SEED_OFFSET = 900_000  # pilot attempts: past any dataset's attempt indices
MAX_DATASET_ATTEMPTS = _SEED_OFFSET


class PilotError(ValueError):
    """A set-back file that cannot be used; names the file."""


@dataclasses.dataclass(frozen=True)
class Pilot:
    """The candidate bands (m: 2 cm wide, one every cm) and the attempts tried in each."""
    bands: Tuple[Tuple[float, float], ...] = tuple(
        (round(0.01 * i, 2), round(0.01 * i + 0.02, 2)) for i in range(1, 8))
    attempts: int = 30

    def __post_init__(self):
        if not self.bands or self.attempts < 1:
            raise ValueError("a set-back pilot needs bands and at least one attempt each")
        if not all(0.0 <= low < high for low, high in self.bands):
            raise ValueError(f"each band needs 0 <= low < high, got {self.bands}")

    def seeds(self, seed: int, band: int) -> List[int]:
        """The pilot's attempt seeds in band number `band` (disjoint across bands)."""
        start = seed * 1_000_003 + _SEED_OFFSET + band * self.attempts
        return list(range(start, start + self.attempts))


def sampler(band: Sequence[float]) -> grasps.GraspSampler:
    """The grasp sampler with this set-back band, the rest as the default."""
    return grasps.GraspSampler(set_back=(float(band[0]), float(band[1])))


def kept_in_band(env, mesh, band: Sequence[float], seeds: Sequence[int]) -> int:
    """How many of the attempts with these seeds held, set back within `band`."""
    chosen = sampler(band)
    return sum(grasps.attempt(env, s, chosen, mesh=mesh) is not None for s in seeds)


def choose(pilot: Pilot, kept: Sequence[int]) -> Tuple[float, float]:
    """The band that kept the most (ties: the earlier one)."""
    if len(kept) != len(pilot.bands):
        raise ValueError(f"{len(kept)} counts for {len(pilot.bands)} bands")
    best = max(range(len(kept)), key=lambda i: (kept[i], -i))
    return tuple(pilot.bands[best])


def key(pilot: Pilot, seed: int, physics: str, described=None) -> Dict:
    """What a pilot's choice depends on; `described`: the object (JSON-able)."""
    return dict(pilot=dataclasses.asdict(pilot), seed=seed, physics=physics,
                sampler=dataclasses.asdict(grasps.GraspSampler()), object=described)


def write(path, pilot: Pilot, seed: int, physics: str, kept: Sequence[int],
          described=None) -> Dict:
    chosen = dict(band=list(choose(pilot, kept)), kept=[int(k) for k in kept],
                  key=key(pilot, seed, physics, described))
    fileio.atomic_write(pathlib.Path(path), json.dumps(chosen, indent=1).encode())
    return chosen


def stored_band(path):
    """The band a set-back file holds, unchecked against any pilot; None if absent."""
    path = pathlib.Path(path)
    if not path.exists():
        return None
    try:
        band = json.loads(path.read_text())["band"]
        return (float(band[0]), float(band[1]))
    except (OSError, ValueError, KeyError, TypeError, IndexError) as e:
        raise PilotError(f"{path}: not a readable set-back file ({e})") from e


def recorded_band(bundle_dir):
    """The band a synergy bundle's grasp data were made in, as its synergy.json
    records it (`info.grasp_set_back`); None if it records none or is absent. A file
    that cannot be read that way raises PilotError naming it."""
    meta = pathlib.Path(bundle_dir, "synergy.json")
    if not meta.exists():
        return None
    try:
        band = json.loads(meta.read_text()).get("info", {}).get("grasp_set_back")
        if band is None:
            return None
        low, high = float(band[0]), float(band[1])
    except (OSError, ValueError, AttributeError, KeyError, IndexError, TypeError) as e:
        raise PilotError(f"{meta}: no readable grasp set-back band ({type(e).__name__}: "
                         f"{e}); rebuild the bundle") from e
    if not 0.0 <= low < high:
        raise PilotError(f"{meta}: grasp set-back band {band} needs 0 <= low < high")
    return low, high


def read(path, pilot: Pilot, seed: int, physics: str, described=None):
    """The choice kept at `path` by the same pilot; None if there is none yet."""
    path = pathlib.Path(path)
    if not path.exists():
        return None
    try:
        chosen = json.loads(path.read_text())
        band = tuple(float(v) for v in chosen["band"])
        stored_key = chosen["key"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise PilotError(f"{path}: not a readable set-back file ({e}); delete it to run "
                         "the pilot again") from e
    if json.loads(json.dumps(key(pilot, seed, physics, described))) != stored_key:
        raise PilotError(f"{path}: chosen by another pilot (object, bands, attempts, seed, "
                         "physics or sampler); use another output directory")
    if len(band) != 2:
        raise PilotError(f"{path}: a band needs two numbers, got {chosen['band']}")
    return dict(chosen, band=band)
