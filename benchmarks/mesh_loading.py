"""Seconds to load a large mesh as a prop: first load (CoACD apart) and second load.

Two made-up scans of about 100k faces each, written to a temporary folder: an
already-convex one (an ellipsoid, no decomposition) and a non-convex one (a
ring, decomposed by CoACD and cached). Each is loaded twice with a fresh cache;
the first load's time is split into CoACD and everything else.

    python benchmarks/mesh_loading.py --out=results/mesh_loading.md
    python benchmarks/mesh_loading.py --faces=20000
"""

import tempfile
import time

import numpy as np
import trimesh
from absl import app, flags

from synergy_suite import cli
from synergy_suite.tasks import props

_FACES = flags.DEFINE_integer("faces", 100_000, "About how many faces each scan has.")
_OUT = flags.DEFINE_string("out", None, "Also write the printed report, with the machine "
                           "and versions, to this markdown file.")
# The targets, checked in the last lines.
FIRST_LOAD_OUTSIDE_COACD_S = 5.0
SECOND_LOAD_S = 2.0


def scans(faces):
    """(name, mesh) of the two scans, about `faces` faces each, with scan-like noise
    along the normals (the ring keeps its hole)."""
    rng = np.random.default_rng(0)
    count = int(np.sqrt(faces / 4)) + 1  # a uv sphere has about 4 count^2 faces
    ellipsoid = trimesh.creation.uv_sphere(radius=1.0, count=[count, count])
    ellipsoid.apply_scale([0.045, 0.035, 0.03])
    ellipsoid = ellipsoid.convex_hull  # convex, watertight, about `faces` faces
    sections = int(np.sqrt(faces)) + 1  # a torus has 2 major x minor faces
    ring = trimesh.creation.torus(major_radius=0.05, minor_radius=0.015,
                                  major_sections=sections, minor_sections=sections // 2 + 1)
    ring.vertices += ring.vertex_normals * rng.normal(0, 2e-4, (len(ring.vertices), 1))
    return [("convex ellipsoid", ellipsoid), ("ring (CoACD)", ring)]


def main(argv):
    del argv
    coacd_seconds = [0.0]
    decompose = props._decompose

    def timed_decompose(*args):
        start = time.perf_counter()
        try:
            return decompose(*args)
        finally:
            coacd_seconds[0] += time.perf_counter() - start

    props._decompose = timed_decompose
    lines = []

    def emit(line):
        print(line, flush=True)
        lines.append(line)

    emit(f"{'scan':18s} {'faces':>7s} {'first load':>10s} {'CoACD':>7s} "
          f"{'first - CoACD':>13s} {'second load':>11s}")
    worst_first = worst_second = 0.0
    with tempfile.TemporaryDirectory() as root:
        for name, mesh in scans(_FACES.value):
            path = f"{root}/{name.split()[0]}.stl"
            mesh.export(path)
            cache = f"{root}/cache_{name.split()[0]}"
            coacd_seconds[0] = 0.0
            start = time.perf_counter()
            props.MeshProp.from_file(path, cache_dir=cache)
            first = time.perf_counter() - start
            coacd = coacd_seconds[0]
            start = time.perf_counter()
            props.MeshProp.from_file(path, cache_dir=cache)
            second = time.perf_counter() - start
            worst_first = max(worst_first, first - coacd)
            worst_second = max(worst_second, second)
            emit(f"{name:18s} {len(mesh.faces):7d} {first:10.2f} {coacd:7.2f} "
                 f"{first - coacd:13.2f} {second:11.2f}")
    emit(f"first load outside CoACD: worst {worst_first:.2f} s (target <= "
         f"{FIRST_LOAD_OUTSIDE_COACD_S:g} s: "
         f"{'met' if worst_first <= FIRST_LOAD_OUTSIDE_COACD_S else 'MISSED'})")
    emit(f"second load: worst {worst_second:.2f} s (target <= {SECOND_LOAD_S:g} s: "
         f"{'met' if worst_second <= SECOND_LOAD_S else 'MISSED'})")
    if _OUT.value:
        from importlib.metadata import version
        import recorded_states
        recorded_states.write_report(
            _OUT.value, "Mesh loading", "mesh_loading.py", f"--faces={_FACES.value}", lines,
            f", trimesh {version('trimesh')}, coacd {version('coacd')}")


if __name__ == "__main__":
    cli.run(main)
