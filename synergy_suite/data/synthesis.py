"""Grasp generation at scale, and the datasets assembled from it.

Generation is split into chunks of consecutive attempt seeds per object. Each
chunk is one job for a worker process and one atomically written file under
`OUT/grasps/<object>/`, so a crash loses at most the chunks in flight and a
rerun skips every chunk on disk. An object is done once its first chunks (in
seed order) hold `target_grasps` kept grasps; the datasets use exactly those,
so the result does not depend on how many workers ran or in which order the
chunks finished.

Assembly turns each object's kept grasps into
- a contact-map dataset: clouds sampled from the contact maps of distinct
  grasps under a random rotation, split 90/10 (paper 2.2.4);
- a haptic-map dataset: (cloud, 22 joint angles) pairs, each grasp's map sampled
  several times to make up the count (fresh points, same frame), split 80/20 by
  grasp so that no test grasp is seen in training (paper 2.3.3).
"""

import concurrent.futures
import dataclasses
import functools
import json
import pathlib
import time
from typing import Dict, List, Optional, Sequence, Union

import numpy as np
import tqdm

from synergy_suite import fileio, processes
from synergy_suite.data import contactdb, datasets, grasps, set_back
from synergy_suite.tasks import objects, physics as physics_lib
from synergy_suite.tasks.mesh_object import MeshObject

CHUNK_FORMAT_VERSION = 3  # 2: finger commands; 3: pre-shapes, closing without randomness
MIN_CLOUDS = 5  # per dataset: its 10 % test split holds at least one
MIN_POINTS = 16  # per cloud


class GenerationError(RuntimeError):
    """A grasp chunk on disk that cannot be used; names the file."""


@dataclasses.dataclass(frozen=True)
class GenerationConfig:
    # Built-in object names, or tasks.MeshObject descriptions of a user's meshes.
    objects: Sequence[Union[str, MeshObject]] = objects.NAMES
    target_grasps: int = 300  # kept grasps per object
    max_attempts: int = 3000  # per object; stops an object that rarely holds
    chunk_size: int = 25
    workers: int = 2  # 0: run in this process
    seed: int = 0
    contact_clouds: int = 162  # per object (paper: 162)
    haptic_pairs: int = 2730  # per object (paper: 2730)
    haptic_rotation: bool = False  # rotate the resampled haptic clouds too
    num_points: int = contactdb.DEFAULT_POINTS
    threshold: float = contactdb.DEFAULT_THRESHOLD
    # The physics scene grasps are tested in (tasks/physics.py); part of the chunk key,
    # since whether a grasp holds depends on it.
    physics: str = physics_lib.DEFAULT_SCENE
    # Each object's set-back band, chosen by trial before its chunks (data/set_back.py).
    pilot: set_back.Pilot = set_back.Pilot()

    def __post_init__(self):
        unknown = sorted({o for o in self.objects if isinstance(o, str)} - set(objects.NAMES))
        if unknown:
            raise ValueError(f"unknown objects {unknown}; known: {list(objects.NAMES)}")
        if self.target_grasps < 2 or self.chunk_size < 1 or self.max_attempts < self.chunk_size:
            raise ValueError("need target_grasps >= 2, chunk_size >= 1 and "
                             "max_attempts >= chunk_size")
        if self.max_attempts > set_back.MAX_DATASET_ATTEMPTS:
            raise ValueError(f"max_attempts must be at most {set_back.MAX_DATASET_ATTEMPTS} "
                             "(the set-back pilot's seeds lie beyond)")
        if min(self.contact_clouds, self.haptic_pairs) < MIN_CLOUDS:
            raise ValueError(f"need contact_clouds and haptic_pairs >= {MIN_CLOUDS} (a test "
                             f"split of 10 %), got {self.contact_clouds} and {self.haptic_pairs}")
        if self.num_points < MIN_POINTS:
            raise ValueError(f"need num_points >= {MIN_POINTS}, got {self.num_points}")
        physics_lib.get(self.physics)

    def chunk_key(self, object_name: str, band) -> str:
        """What a chunk's contents depend on; a chunk made otherwise is refused."""
        sampler = dataclasses.asdict(set_back.sampler(band))
        return json.dumps(dict(object=described(object_name), seed=self.seed, chunk_size=self.chunk_size,
                               sampler=sampler, physics=self.physics), sort_keys=True)


def attempt_seed(config: GenerationConfig, index: int) -> int:
    return config.seed * 1_000_003 + index


def described(obj):
    """What an object's grasps depend on (JSON-able): a built-in's name, or a mesh's
    description without its path (a moved file keeps its grasps; a changed one not)."""
    if isinstance(obj, str):
        return obj
    return dataclasses.asdict(dataclasses.replace(obj, path=""))


def label(obj) -> str:
    """A built-in object's name, or a MeshObject's label: its folder and file names."""
    return obj if isinstance(obj, str) else obj.label


def chunk_path(out, object_name, chunk: int) -> pathlib.Path:
    return pathlib.Path(out) / "grasps" / label(object_name) / f"chunk_{chunk:05d}.npz"


@functools.lru_cache(maxsize=None)
def attempt_environment(object_name: str, physics: str = physics_lib.DEFAULT_SCENE):
    """One relocate environment and densified mesh per object and scene per process."""
    from synergy_suite import tasks
    task = f"relocate_{object_name}" if isinstance(object_name, str) else object_name
    env = tasks.load(task, seed=0, time_limit=10 ** 6, physics=physics)
    env.reset()
    return env, grasps.densified_mesh(env.task.prop)


def object_mesh(object_name: str):
    """The densified mesh the contact maps of `object_name` are defined on."""
    prop = (objects.make(object_name) if isinstance(object_name, str)
            else object_name.make_prop())
    return grasps.densified_mesh(prop)


def band_path(out, object_name: str) -> pathlib.Path:
    return pathlib.Path(out) / "grasps" / label(object_name) / set_back.FILE_NAME


def chosen_band(out, object_name: str, config: GenerationConfig):
    """The set-back band the pilot chose for `object_name` under `out`, or None."""
    chosen = _pilot_choice(out, object_name, config)
    return None if chosen is None else chosen["band"]


def _pilot_choice(out, object_name, config: GenerationConfig):
    """The pilot's set_back.json for `object_name` under `out` (band and counts), or None."""
    try:
        return set_back.read(band_path(out, object_name), config.pilot, config.seed,
                             config.physics, described(object_name))
    except set_back.PilotError as e:
        raise GenerationError(str(e)) from e


def run_pilot_band(object_name: str, band: int, config: GenerationConfig) -> int:
    """Kept grasps of the pilot's attempts in band number `band`."""
    env, mesh = attempt_environment(object_name, config.physics)
    return set_back.kept_in_band(env, mesh, config.pilot.bands[band],
                                 config.pilot.seeds(config.seed, band))


def run_chunk(out, object_name: str, chunk: int, config: GenerationConfig) -> dict:
    """Attempts one chunk of seeds and writes its kept grasps; returns its summary."""
    env, mesh = attempt_environment(object_name, config.physics)
    band = chosen_band(out, object_name, config)
    sampler = set_back.sampler(band)
    start = time.process_time()
    seeds = [attempt_seed(config, chunk * config.chunk_size + k)
             for k in range(config.chunk_size)]
    kept = [r for r in (grasps.attempt(env, s, sampler, mesh=mesh) for s in seeds)
            if r is not None]
    counts = np.array([len(r.contact_points) for r in kept], np.int64)
    arrays = dict(
        format_version=np.int64(CHUNK_FORMAT_VERSION), key=np.str_(config.chunk_key(object_name, band)),
        attempted=np.int64(len(seeds)), cpu_seconds=np.float64(time.process_time() - start),
        seeds=np.array([r.seed for r in kept], np.int64),
        pre_shapes=np.array([r.pre_shape for r in kept], np.float32).reshape(-1, 22),
        joint_angles=np.array([r.joint_angles for r in kept], np.float32).reshape(-1, 22),
        finger_commands=np.array([r.finger_commands for r in kept], np.float32).reshape(-1, 22),
        contact_counts=counts,
        contact_points=np.concatenate([r.contact_points for r in kept]).astype(np.float32)
        if kept else np.zeros((0, 3), np.float32),
        contact_maps=np.array([r.contact_map for r in kept], np.float16).reshape(
            -1, len(mesh.vertices)),
        precision=np.array([r.precision for r in kept], bool))
    with fileio.atomic_output(chunk_path(out, object_name, chunk)) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
    return dict(kept=len(kept), attempted=len(seeds))


def read_chunk(path, config: GenerationConfig, object_name: str, band) -> dict:
    """A chunk's arrays, checked against the config that asks for them."""
    try:
        with np.load(path, allow_pickle=False) as data:
            chunk = {k: data[k] for k in data.files}
    except Exception as e:
        raise GenerationError(f"{path}: unreadable grasp chunk ({e}); delete it to "
                              "regenerate it") from e
    if int(chunk.get("format_version", -1)) != CHUNK_FORMAT_VERSION:
        raise GenerationError(f"{path}: chunk format {chunk.get('format_version')}, "
                              f"expected {CHUNK_FORMAT_VERSION}; regenerate into a new "
                              "output directory")
    if str(chunk["key"]) != config.chunk_key(object_name, band):
        raise GenerationError(f"{path}: made with other settings (seed, chunk size or "
                              "sampler); use another output directory")
    return chunk


def _done_chunks(out, object_name, config) -> Dict[int, dict]:
    folder = pathlib.Path(out) / "grasps" / label(object_name)
    found = {}
    band = chosen_band(out, object_name, config)
    chunks = sorted(folder.glob("chunk_*.npz"))
    if chunks and band is None:
        raise GenerationError(f"{folder}: grasp chunks without the {set_back.FILE_NAME} "
                              "they were made with; use another output directory")
    for path in chunks:
        chunk = read_chunk(path, config, object_name, band)
        found[int(path.stem.split("_")[1])] = dict(kept=len(chunk["seeds"]),
                                                   attempted=int(chunk["attempted"]))
    return found


def _prefix_kept(done: Dict[int, dict]) -> int:
    total, chunk = 0, 0
    while chunk in done:
        total += done[chunk]["kept"]
        chunk += 1
    return total


def _object_finished(done, config) -> bool:
    contiguous = 0
    while contiguous in done:
        contiguous += 1
    return (_prefix_kept(done) >= config.target_grasps
            or contiguous * config.chunk_size >= config.max_attempts)


def _run_pilots(out, config: GenerationConfig, pool, progress: bool) -> None:
    """Chooses the set-back band of every object that has none under `out` yet."""
    names = [n for n in config.objects if chosen_band(out, n, config) is None]
    jobs = [(n, band) for n in names for band in range(len(config.pilot.bands))]
    if not jobs:
        return
    bar = tqdm.tqdm(total=len(jobs), desc=f"set-back pilot ({config.pilot.attempts} "
                    "attempts per band)", unit="band", disable=not progress)
    if pool is None:
        kept = {}
        for job in jobs:
            kept[job] = run_pilot_band(*job, config)
            bar.update(1)
    else:
        futures = {pool.submit(run_pilot_band, *job, config): job for job in jobs}
        for _ in concurrent.futures.as_completed(futures):
            bar.update(1)
        kept = {job: future.result() for future, job in futures.items()}
    bar.close()
    for name in names:
        counts = [kept[(name, band)] for band in range(len(config.pilot.bands))]
        band_path(out, name).parent.mkdir(parents=True, exist_ok=True)
        set_back.write(band_path(out, name), config.pilot, config.seed, config.physics, counts,
                       described(name))


def _pool(config: GenerationConfig):
    return processes.worker_pool(config.workers)


def choose_bands(out, config: GenerationConfig, progress: bool = True) -> Dict[str, dict]:
    """The set-back pilot alone: each object's band and kept counts (its set_back.json)."""
    if config.workers <= 0:
        _run_pilots(out, config, None, progress)
    else:
        with _pool(config) as pool:
            _run_pilots(out, config, pool, progress)
    return {name: set_back.read(band_path(out, name), config.pilot, config.seed,
                                config.physics, described(name)) for name in config.objects}


def pilot_table(config: GenerationConfig, chosen: Dict[str, dict]) -> str:
    """Markdown: the grasps each candidate band kept in the pilot, and the choice."""
    bands = ["-".join(f"{100 * v:g}" for v in band) for band in config.pilot.bands]
    lines = [f"| object | {' | '.join(bands)} | chosen (cm) |",
             "|---" * (len(bands) + 2) + "|"]
    for name, c in chosen.items():
        band = "-".join(f"{100 * v:g}" for v in c["band"])
        lines.append(f"| {label(name)} | {' | '.join(str(k) for k in c['kept'])} | {band} |")
    return "\n".join(lines) + "\n"


def run_outcomes(out, object_name, start: int, stop: int, config: GenerationConfig) -> Dict[str, int]:
    """How attempts number `start` to `stop` - 1 of `object_name`'s grasp data end
    (counts of grasps.OUTCOMES), in the band its pilot chose: the very attempts its
    chunks make, so the kept count is theirs."""
    env, mesh = attempt_environment(object_name, config.physics)
    sampler = set_back.sampler(chosen_band(out, object_name, config))
    counts = dict.fromkeys(grasps.OUTCOMES, 0)
    for index in range(start, stop):
        counts[grasps.attempt_outcome(env, attempt_seed(config, index), sampler, mesh=mesh)[1]] += 1
    return counts


def outcomes(out, config: GenerationConfig, attempts: int,
             progress: bool = True) -> Dict[str, Dict[str, int]]:
    """How each object's first `attempts` grasp attempts end, after its set-back pilot
    (run if it has not been); writes no chunk. Why: a shape that keeps few grasps
    shows which stage loses them (placement, closing, lift or shake)."""
    if attempts < 1:
        raise ValueError(f"need at least one attempt, got {attempts}")
    jobs = [(name, start, min(start + config.chunk_size, attempts))
            for name in config.objects for start in range(0, attempts, config.chunk_size)]
    bar = tqdm.tqdm(total=len(config.objects) * attempts, unit="attempt",
                    desc="attempt outcomes", disable=not progress)

    def counted(done):
        bar.update(done[2] - done[1])
    if config.workers <= 0:
        _run_pilots(out, config, None, progress)
        results = {}
        for job in jobs:
            results[job] = run_outcomes(out, *job, config)
            counted(job)
    else:
        with _pool(config) as pool:
            _run_pilots(out, config, pool, progress)
            futures = {pool.submit(run_outcomes, out, *job, config): job for job in jobs}
            for future in concurrent.futures.as_completed(futures):
                counted(futures[future])
            results = {job: future.result() for future, job in futures.items()}
    bar.close()
    totals = {label(name): dict.fromkeys(grasps.OUTCOMES, 0) for name in config.objects}
    for (name, _, _), counts in results.items():
        for outcome, count in counts.items():
            totals[label(name)][outcome] += count
    return totals


def outcome_table(out, config: GenerationConfig, totals: Dict[str, Dict[str, int]]) -> str:
    """Markdown: each object's band and how its attempts ended (count and share)."""
    lines = [f"| object | set-back band (pilot) cm | attempts | {' | '.join(grasps.OUTCOMES)} |",
             "|---" * (len(grasps.OUTCOMES) + 3) + "|"]
    for name in config.objects:
        counts = totals[label(name)]
        total = sum(counts.values())
        band = "-".join(f"{100 * v:g}" for v in chosen_band(out, name, config))
        cells = " | ".join(f"{counts[o]} ({100 * counts[o] / total:.1f} %)" for o in grasps.OUTCOMES)
        lines.append(f"| {label(name)} | {band} | {total} | {cells} |")
    return "\n".join(lines) + "\n"


def generate(out, config: GenerationConfig, progress: bool = True) -> Dict[str, dict]:
    """Runs (or resumes) grasp generation for every object of `config`: the set-back
    pilot of each object, then its chunks. A GenerationError before any chunk when an
    object's pilot kept no grasp in any band."""
    if config.workers <= 0:
        _run_pilots(out, config, None, progress)
        _refuse_ungraspable(out, config)
        return _generate_chunks(out, config, None, progress)
    with _pool(config) as pool:
        _run_pilots(out, config, pool, progress)
        _refuse_ungraspable(out, config)
        return _generate_chunks(out, config, pool, progress)


def _refuse_ungraspable(out, config: GenerationConfig) -> None:
    """Fails fast where the pilot found nothing: with none of its attempts kept, the
    chunks would spend max_attempts for a few grasps at best (a wide bowl: 0 of 210
    in the pilot, then 19 of 3000)."""
    for name in config.objects:
        chosen = _pilot_choice(out, name, config)
        if chosen is not None and not any(chosen["kept"]):
            tried = len(config.pilot.bands) * config.pilot.attempts
            raise GenerationError(
                f"{label(name)}: the set-back pilot kept none of its {tried} attempts in "
                f"any band ({band_path(out, name)}); the synthesizer's approach (the palm "
                "over the object's centre, fingers closing across it) does not grasp "
                "this shape, so its grasp attempts were not started")


def _generate_chunks(out, config: GenerationConfig, pool, progress: bool):
    done = {name: _done_chunks(out, name, config) for name in config.objects}
    max_chunks = config.max_attempts // config.chunk_size
    next_chunk = {name: 0 for name in config.objects}
    in_flight = {}
    bar = tqdm.tqdm(desc="grasp chunks", unit="chunk", disable=not progress)

    def pending(name):
        return sum(1 for n, _ in in_flight.values() if n == name)

    def next_job():
        for name in config.objects:  # object-major: workers reuse their environment
            if _object_finished(done[name], config):
                continue
            expected = sum(c["kept"] for c in done[name].values())
            rate = max(_kept_rate(done[name]), 0.1)
            if pending(name) and (expected + pending(name) * rate * config.chunk_size
                                  >= config.target_grasps):
                continue  # enough already on the way for this object
            while next_chunk[name] in done[name]:
                next_chunk[name] += 1
            if next_chunk[name] < max_chunks:
                next_chunk[name] += 1
                return name, next_chunk[name] - 1
        return None

    def record(name, chunk, summary):
        done[name][chunk] = summary
        bar.update(1)
        bar.set_postfix_str(" ".join(f"{label(n)[:5]}={min(_prefix_kept(done[n]), config.target_grasps)}"
                                     for n in config.objects))

    if pool is None:
        while (job := next_job()) is not None:
            record(*job, run_chunk(out, *job, config))
    else:
        while True:
            while len(in_flight) < config.workers and (job := next_job()) is not None:
                in_flight[pool.submit(run_chunk, out, *job, config)] = job
            if not in_flight:
                break
            finished, _ = concurrent.futures.wait(
                in_flight, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in finished:
                record(*in_flight.pop(future), future.result())
    bar.close()
    return {name: generation_stats(out, name, config) for name in config.objects}


def _kept_rate(done: Dict[int, dict]) -> float:
    attempted = sum(c["attempted"] for c in done.values())
    return sum(c["kept"] for c in done.values()) / attempted if attempted else 0.0


def kept_grasps(out, object_name: str, config: GenerationConfig) -> dict:
    """The first `target_grasps` kept grasps in seed order, and what it took."""
    parts, attempted, cpu, chunk = [], 0, 0.0, 0
    while (path := chunk_path(out, object_name, chunk)).exists():
        if sum(len(p["seeds"]) for p in parts) >= config.target_grasps:
            break
        part = read_chunk(path, config, object_name, chosen_band(out, object_name, config))
        parts.append(part)
        attempted += int(part["attempted"])
        cpu += float(part["cpu_seconds"])
        chunk += 1
    if not parts:
        raise GenerationError(f"no grasp chunks for {label(object_name)} under {out}; run "
                              "generation first")
    n = config.target_grasps
    offsets = [np.cumsum(np.concatenate([[0], p["contact_counts"]])) for p in parts]
    contact_points = [p["contact_points"][o[i]:o[i + 1]] for p, o in zip(parts, offsets)
                      for i in range(len(p["seeds"]))]
    return dict(
        seeds=np.concatenate([p["seeds"] for p in parts])[:n],
        pre_shapes=np.concatenate([p["pre_shapes"] for p in parts])[:n],
        joint_angles=np.concatenate([p["joint_angles"] for p in parts])[:n],
        finger_commands=np.concatenate([p["finger_commands"] for p in parts])[:n],
        contact_maps=np.concatenate([p["contact_maps"] for p in parts])[:n],
        precision=np.concatenate([p["precision"] for p in parts])[:n],
        contact_points=contact_points[:n], attempted=attempted, cpu_seconds=cpu)


def distinct_count(joint_angles: np.ndarray, resolution: float = 0.01) -> int:
    """Grasps whose joint angles differ somewhere by at least `resolution` rad."""
    return int(len(np.unique(np.round(np.asarray(joint_angles) / resolution), axis=0)))


def generation_stats(out, object_name: str, config: GenerationConfig) -> dict:
    grasp_set = kept_grasps(out, object_name, config)
    kept = len(grasp_set["seeds"])
    return dict(object=label(object_name), set_back=list(chosen_band(out, object_name, config)),
                attempted=grasp_set["attempted"], kept=kept,
                kept_rate=kept / grasp_set["attempted"],
                distinct=distinct_count(grasp_set["joint_angles"]),
                precision=int(grasp_set["precision"].sum()),
                cpu_seconds=round(grasp_set["cpu_seconds"], 1))


def _clouds(mesh, contact_map, count, rng, rotate_from, config, source):
    clouds = []
    for k in range(count):
        points, _ = contactdb.sample_contact_points(
            mesh, contact_map.astype(np.float64), config.num_points, config.threshold, rng,
            rotate=k >= rotate_from, source=source)
        clouds.append(points.astype(np.float32))
    return clouds


def assemble(out, object_name: str, config: GenerationConfig) -> Dict[str, pathlib.Path]:
    """Writes the contact-map and haptic-map datasets of one object; returns their paths."""
    grasp_set = kept_grasps(out, object_name, config)
    n = len(grasp_set["seeds"])
    if n < config.target_grasps:
        raise GenerationError(f"{label(object_name)}: only {n} kept grasps in "
                              f"{grasp_set['attempted']} attempts, {config.target_grasps} "
                              "asked for; raise max_attempts")
    mesh = object_mesh(object_name)
    maps = grasp_set["contact_maps"]
    if maps.shape[1] != len(mesh.vertices):
        raise GenerationError(f"{label(object_name)}: contact maps have {maps.shape[1]} vertices, "
                              f"the mesh {len(mesh.vertices)}; regenerate the grasps")
    rng = np.random.default_rng([config.seed, _stream(object_name)])
    name = label(object_name)
    source = f"{name} grasp"

    # Contact maps: distinct grasps first, each cloud under a random rotation.
    order = rng.permutation(n)
    contact = [_clouds(mesh, maps[order[i % n]], 1, rng, 0, config, source)[0]
               for i in range(config.contact_clouds)]
    contact_set = datasets.Dataset(
        kind="contact_map", object_name=name, points=np.stack(contact),
        is_test=datasets.split_mask(config.contact_clouds, 0.1, rng))

    # Haptic pairs: per grasp one cloud as grasped, the rest resampled from the same
    # map (rotated too only if `haptic_rotation`). Measured on the apple (z=4, 500
    # CNF iterations): with rotations the regressor's normalized training MSE was
    # 0.57 and its test MSE 0.0142 rad^2; without, 0.094 and 0.0153. Test error is
    # about the same either way; unrotated clouds keep one grasp one code.
    per_grasp = np.full(n, config.haptic_pairs // n)
    per_grasp[: config.haptic_pairs % n] += 1
    clouds, ids = [], []
    for g in range(n):
        clouds += _clouds(mesh, maps[g], int(per_grasp[g]), rng,
                          1 if config.haptic_rotation else per_grasp[g], config, source)
        ids += [g] * int(per_grasp[g])
    ids = np.array(ids, np.int64)
    test_grasps = datasets.split_mask(n, 0.2, rng)
    haptic_set = datasets.Dataset(
        kind="haptic_map", object_name=name, points=np.stack(clouds),
        is_test=test_grasps[ids], joint_angles=grasp_set["joint_angles"][ids],
        finger_commands=grasp_set["finger_commands"][ids],
        pre_shapes=grasp_set["pre_shapes"][ids], grasp_ids=grasp_set["seeds"][ids])
    paths = dict(contact_map=dataset_path(out, "contact_map", object_name),
                 haptic_map=dataset_path(out, "haptic_map", object_name))
    datasets.save(paths["contact_map"], contact_set)
    datasets.save(paths["haptic_map"], haptic_set)
    return paths


def _stream(object_name) -> int:
    """The sampling stream of an object: a built-in's index, a mesh's content hash."""
    if isinstance(object_name, str):
        return objects.NAMES.index(object_name)
    return int(object_name.content_hash[:12] or "0", 16)


def dataset_path(out, kind: str, object_name) -> pathlib.Path:
    return pathlib.Path(out) / kind / f"{label(object_name)}.npz"


def assemble_all(out, config: GenerationConfig, progress: bool = True) -> None:
    """Assembles every object's datasets, in parallel over objects."""
    names = list(config.objects)
    bar = tqdm.tqdm(total=len(names), desc="datasets", unit="object", disable=not progress)
    if config.workers <= 0:
        for name in names:
            assemble(out, name, config)
            bar.update(1)
    else:
        with _pool(config) as pool:
            for future in concurrent.futures.as_completed(
                    [pool.submit(assemble, out, name, config) for name in names]):
                future.result()
                bar.update(1)
    bar.close()


def write_stats(out, stats: List[dict], wall_seconds: Optional[float] = None) -> pathlib.Path:
    """stats.json and a Markdown table of attempts, kept and distinct grasps per object."""
    out = pathlib.Path(out)
    fileio.atomic_write(out / "stats.json", json.dumps(
        dict(objects=stats, wall_seconds=wall_seconds), indent=2).encode())
    lines = ["| object | set-back band (pilot) cm | attempted | kept (held through lift and "
             "shake) | kept % | distinct | precision | CPU s |",
             "|---|---|---|---|---|---|---|---|"]
    for s in stats:
        band = "-".join(f"{100 * v:g}" for v in s["set_back"])
        lines.append(f"| {s['object']} | {band} | {s['attempted']} | {s['kept']} | "
                     f"{100 * s['kept_rate']:.1f} | {s['distinct']} | {s['precision']} | "
                     f"{s['cpu_seconds']} |")
    if wall_seconds is not None:
        lines.append(f"\nWall time, generation and assembly: {wall_seconds:.0f} s.")
    path = out / "stats.md"
    fileio.atomic_write(path, ("\n".join(lines) + "\n").encode())
    return path
