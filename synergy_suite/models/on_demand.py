"""A user's mesh gets its grasp data and synergy space the first time a run needs them.

`synergy_bundle(mesh, cache_dir)` runs the two builders of the pipeline
(launch/build_datasets.py, launch/build_synergy.py) for one MeshObject, with
their defaults, in a folder named by the mesh's label and a hash of everything
the result depends on: the file's content and how it is read, and the settings
of both stages. A second run with the same mesh and settings finds the bundle
there; a changed file or setting builds in a new folder. Both stages resume
after a crash (grasp chunks and CNF checkpoints are kept), and a finished stage
is never redone.
"""

import dataclasses
import hashlib
import json
import pathlib
import sys
import time
from typing import Callable, Optional

from synergy_suite import fileio, versions
from synergy_suite.data import set_back, synthesis
from synergy_suite.models import train_configs
from synergy_suite.tasks.mesh_object import MeshObject

FORMAT_VERSION = 1  # of the cache folder's layout
READY_NAME = "ready.json"  # written last: the folder holds a finished bundle


@dataclasses.dataclass(frozen=True)
class OnDemandConfig:
    """The settings of both stages: the command-line builders' defaults at z = 4, but
    for the CNF's length. It trains 600 iterations, not build_synergy.py's 3,500: those
    take about 40 min of 2 cores, most of a user's mesh's 90-min budget for the whole
    pipeline."""
    target_grasps: int = 300
    max_attempts: int = 3000
    pilot_attempts: int = 30
    contact_clouds: int = 162
    haptic_pairs: int = 2730
    z_dim: int = 4
    cnf: train_configs.CNFTrainConfig = train_configs.CNFTrainConfig(iterations=600)
    regressor: train_configs.RegressorTrainConfig = train_configs.RegressorTrainConfig()
    seed: int = 0
    workers: int = 2  # grasp-synthesis processes; not part of the result

    def scaled(self, budget: float) -> "OnDemandConfig":
        """Grasps, attempts, clouds and training iterations times `budget`: a quicker,
        poorer space for budget < 1 (floors keep every stage runnable)."""
        if not budget > 0:
            raise ValueError(f"an object build budget must be positive, got {budget}")
        if budget == 1.0:
            return self
        times = lambda n, floor: max(floor, round(n * budget))
        return dataclasses.replace(
            self, target_grasps=times(self.target_grasps, 4),
            max_attempts=times(self.max_attempts, 200),
            pilot_attempts=times(self.pilot_attempts, 1),
            contact_clouds=times(self.contact_clouds, 10),
            haptic_pairs=times(self.haptic_pairs, 20),
            cnf=dataclasses.replace(self.cnf, iterations=times(self.cnf.iterations, 2)),
            regressor=dataclasses.replace(self.regressor,
                                          iterations=times(self.regressor.iterations, 10)))

    def generation(self, mesh: MeshObject) -> synthesis.GenerationConfig:
        return synthesis.GenerationConfig(
            objects=(mesh,), target_grasps=self.target_grasps, max_attempts=self.max_attempts,
            workers=self.workers, seed=self.seed, contact_clouds=self.contact_clouds,
            haptic_pairs=self.haptic_pairs, pilot=set_back.Pilot(attempts=self.pilot_attempts))

    def build(self, mesh: MeshObject, folder: pathlib.Path):
        """The synergy stage's models.build.BuildConfig."""
        from synergy_suite.models import build
        return build.BuildConfig(
            data_dir=str(folder / "data"), workdir=str(folder / "synergy"),
            objects=(mesh.label,), z_dims=(self.z_dim,), regressor_z_dims=(self.z_dim,),
            cnf=dataclasses.replace(self.cnf, seed=self.seed),
            regressor=dataclasses.replace(self.regressor, seed=self.seed))


def build_errors() -> tuple:
    """What a build raises for a mesh or a cache folder it cannot use; each names the
    problem. A function: the synergy stage's module imports JAX."""
    from synergy_suite.models import build
    return synthesis.GenerationError, set_back.PilotError, build.WorkdirMismatch


def cache_key(mesh: MeshObject, config: OnDemandConfig) -> str:
    """What the bundle depends on, hashed: not the file's path, nor the worker count."""
    if not mesh.content_hash:
        raise ValueError(f"{mesh.path}: describe the mesh first (MeshObject.describe)")
    settings = dataclasses.asdict(dataclasses.replace(config, workers=0))
    text = json.dumps(dict(format=FORMAT_VERSION, mesh=synthesis.described(mesh),
                           chunk_format=synthesis.CHUNK_FORMAT_VERSION, settings=settings),
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def object_folder(cache_dir, mesh: MeshObject, config: OnDemandConfig) -> pathlib.Path:
    return pathlib.Path(cache_dir) / f"{mesh.label}_{cache_key(mesh, config)}"


def bundle_path(folder: pathlib.Path, mesh: MeshObject, config: OnDemandConfig):
    return folder / "synergy" / mesh.label / f"z{config.z_dim}" / "bundle"


def cached_bundle(mesh: MeshObject, cache_dir,
                  config: OnDemandConfig = OnDemandConfig()) -> Optional[pathlib.Path]:
    """The bundle an earlier build of `mesh` with `config` finished; None if none did."""
    folder = object_folder(cache_dir, mesh, config)
    return bundle_path(folder, mesh, config) if (folder / READY_NAME).exists() else None


def _say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def synergy_bundle(mesh: MeshObject, cache_dir, config: OnDemandConfig = OnDemandConfig(),
                   progress: bool = True, say: Callable[[str], None] = _say) -> pathlib.Path:
    """The synergy bundle of `mesh`: found under `cache_dir`, or built there (grasp data,
    then the synergy space, each resumed where an earlier run stopped). Raises
    synthesis.GenerationError when the mesh keeps too few grasps."""
    folder = object_folder(cache_dir, mesh, config)
    bundle = bundle_path(folder, mesh, config)
    if cached_bundle(mesh, cache_dir, config) is not None:
        say(f"{mesh.label}: grasp data and synergy space found in {folder}")
        return bundle
    folder.mkdir(parents=True, exist_ok=True)
    fileio.atomic_write(folder / "object.json", json.dumps(dict(
        mesh=dataclasses.asdict(mesh), settings=dataclasses.asdict(config)), indent=1,
        default=str).encode())
    times = {}
    data_done = folder / "data" / "stats.json"
    generation = config.generation(mesh)
    if not data_done.exists():
        say(f"object stage 1 of 2: grasp data for {mesh.label} ({config.target_grasps} "
            f"grasps, after a set-back pilot) in {folder / 'data'}; resumes if stopped")
        start = time.time()
        stats = synthesis.generate(folder / "data", generation, progress)
        synthesis.assemble_all(folder / "data", generation, progress)
        times["grasp_data_seconds"] = time.time() - start
        synthesis.write_stats(folder / "data", list(stats.values()), times["grasp_data_seconds"])
    say(f"object stage 2 of 2: synergy space of {mesh.label} (encoder + CNF, "
        f"{config.cnf.iterations} iterations, then R(z)) in {folder / 'synergy'}; resumes if "
        "stopped")
    from synergy_suite.models import build, synergy  # JAX: only when a space is built
    start = time.time()
    rows = build.build_object(config.build(mesh, folder), mesh.label, progress)
    times["synergy_seconds"] = time.time() - start
    synergy.load(bundle, object_name=mesh.label)  # a bundle that loads, or an error here
    stats = json.loads(data_done.read_text())["objects"][0]
    fileio.atomic_write(folder / READY_NAME, json.dumps(dict(
        bundle=str(bundle), kept=stats["kept"], attempted=stats["attempted"],
        set_back=stats["set_back"], cnf=rows["cnf"], pca=rows["pca"],
        regressor_worst_joint=rows["regressor"][0]["worst_joint"],
        regressor_worst_error_percent=rows["regressor"][0]["worst_error_percent"],
        versions=versions.report(), **times), indent=1).encode())
    say(f"{mesh.label}: {stats['kept']} of {stats['attempted']} grasps kept; synergy bundle "
        f"{bundle}")
    return bundle
