"""CPU-independent arithmetic: dense layers as NumPy computes them (to rounding), and
a seeded episode of a shipped policy the same to the bit under two BLAS kernels."""

import os
import platform
import subprocess
import sys

import numpy as np
import pytest

from synergy_suite import portable
from synergy_suite.agents.npg import shipped

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_dense_is_x_w_plus_b_for_one_input_and_for_batches():
    rng = np.random.default_rng(0)
    w, b = rng.normal(size=(7, 5)), rng.normal(size=5)
    dense = portable.Dense(w, b)
    x = rng.normal(size=7)
    np.testing.assert_allclose(dense(x), x @ w + b, rtol=1e-12, atol=1e-12)
    batch = rng.normal(size=(3, 2, 7))
    out = dense(batch)
    assert out.shape == (3, 2, 5) and dense.shape == (7, 5)
    np.testing.assert_allclose(out, batch @ w + b, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out[1, 0], dense(batch[1, 0]))  # a row as alone
    assert portable.norm([3.0, 4.0]) == 5.0
    np.testing.assert_allclose(portable.matvec(w.T, x), w.T @ x, rtol=1e-12)


def test_mesh_arithmetic_is_trimeshs_and_numpys_to_rounding():
    import trimesh
    mesh = trimesh.creation.icosphere(2, radius=0.04)
    mesh.apply_translation([0.1, -0.2, 0.3])
    volume, centroid = portable.solid_properties(mesh.vertices, mesh.faces)
    assert volume == pytest.approx(mesh.volume, rel=1e-12)
    np.testing.assert_allclose(centroid, mesh.center_mass, atol=1e-12)
    inside_out = portable.solid_properties(mesh.vertices, mesh.faces[:, ::-1])
    assert inside_out[0] == pytest.approx(-volume, rel=1e-12)
    turn = trimesh.transformations.rotation_matrix(0.7, [0.2, 1.0, -0.4], [0.1, 0, 0])
    np.testing.assert_allclose(portable.transform_points(mesh.vertices, turn),
                               mesh.copy().apply_transform(turn).vertices, atol=1e-15)
    other = trimesh.transformations.translation_matrix([1.0, 2.0, 3.0])
    np.testing.assert_allclose(portable.compose(turn, other), turn @ other, atol=1e-15)


def test_dense_refuses_inputs_and_weights_of_the_wrong_shape():
    with pytest.raises(ValueError, match="needs W"):
        portable.Dense(np.zeros((3, 2)), np.zeros(3))
    with pytest.raises(ValueError, match="of 3 inputs got an input of shape"):
        portable.Dense(np.zeros((3, 2)), np.zeros(2))(np.zeros(4))


_EPISODE = """
import hashlib, os, numpy as np
from synergy_suite.agents.npg import shipped
from synergy_suite import tasks
rng = np.random.default_rng(0)
x, w = rng.normal(size=64), rng.normal(size=(64, 30))
print("blas", hashlib.sha256((x @ w).tobytes()).hexdigest())
env = tasks.load("relocate_flashlight", action_space="joints")
model = env.physics.model
print("model", hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in (
    model.body_mass, model.body_inertia, model.body_ipos, model.mesh_vert))).hexdigest())
check = shipped.check(os.path.join(shipped.DIR, "relocate_apple_synergy_grip"), 1)
print("episode", check["successes"], repr(check["returns"]))
"""


def _episode_under(kernel, numpy_disabled=""):
    env = dict(os.environ, OPENBLAS_CORETYPE=kernel, NPY_DISABLE_CPU_FEATURES=numpy_disabled)
    result = subprocess.run([sys.executable, "-c", _EPISODE], cwd=ROOT, capture_output=True,
                            text=True, timeout=600, env=env)
    assert result.returncode == 0, result.stderr
    lines = dict(l.split(" ", 1) for l in result.stdout.splitlines() if " " in l)
    return lines["blas"], lines["model"], lines["episode"]


def _has_avx2() -> bool:
    try:
        with open("/proc/cpuinfo") as f:
            return " avx2" in f.read()
    except OSError:
        return False


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64") or not _has_avx2(),
                    reason="OpenBLAS's Haswell (AVX2) and Nehalem kernels are compared")
def test_a_shipped_policy_replays_to_the_bit_under_two_blas_kernels():
    """Haswell's and Nehalem's OpenBLAS kernels sum a product in different orders (the
    first line shows it); neither a prop's geometry and mass (the flashlight's two
    parts) nor an episode (placement, IK, policy, R(z), physics) sees the difference,
    nor NumPy's own loops limited to AVX2 where the CPU has AVX-512 (as on an AVX2
    machine; NumPy's SSE-only baseline, for CPUs before AVX2, gives other bits)."""
    if "relocate_apple_synergy_grip" not in shipped.available():
        pytest.skip("the apple's synergy_grip policy does not ship")
    haswell = _episode_under("Haswell")
    nehalem = _episode_under("Nehalem", numpy_disabled="X86_V4 AVX512_ICL AVX512_SPR")
    if haswell[0] == nehalem[0]:
        pytest.skip("NumPy's BLAS here gives the same bits under both kernels (not "
                    "OpenBLAS, or a build without DYNAMIC_ARCH): nothing to compare")
    assert haswell[1:] == nehalem[1:]
