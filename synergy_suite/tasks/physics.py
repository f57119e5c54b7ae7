"""How the relocate scene is simulated: MuJoCo's solver options and the step size.

A scene is a named, frozen `PhysicsOptions`. `dapg` is the scene DAPG's files
define (five 2 ms steps per 10 ms control step, Newton with a 20-iteration
noslip pass); it stays available so that benchmarks and the fidelity check can
set the old scene beside the new one. `fast`, the default, is what the step
profile and the fidelity check chose (results/step_profile.md,
results/physics_fidelity/). The control step (10 ms), the horizon and the
reward are the same in every scene: only how the physics between two control
steps is integrated changes.
"""

import dataclasses
from typing import Dict, Union

CONTROL_TIMESTEP = 0.01  # s: DAPG's frame skip 5 of 2 ms


@dataclasses.dataclass(frozen=True)
class PhysicsOptions:
    substeps: int = 5  # physics steps per control step: timestep = 10 ms / substeps
    iterations: int = 20  # main solver iterations (MuJoCo option.iterations)
    ls_iterations: int = 50  # line-search iterations
    tolerance: float = 1e-8
    # The post-solve pass that removes contact slip. It is what keeps grasps from
    # creeping under pyramidal cones, and elliptic cones alone do not replace it.
    noslip_iterations: int = 20

    def __post_init__(self):
        for name in ("substeps", "iterations", "ls_iterations"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not (isinstance(self.noslip_iterations, int) and self.noslip_iterations >= 0):
            raise ValueError(f"noslip_iterations must be an integer >= 0, got "
                             f"{self.noslip_iterations!r}")
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be positive, got {self.tolerance!r}")

    @property
    def timestep(self) -> float:
        """MuJoCo's physics timestep (s)."""
        return CONTROL_TIMESTEP / self.substeps


SCENES: Dict[str, PhysicsOptions] = {
    "dapg": PhysicsOptions(),
    # 5 ms physics steps: a step costs about the same, so a control step 2/5 as much.
    # implicitfast keeps the arm's stiff servos stable at this step; the grasps hold
    # as before (the fidelity check).
    "fast": PhysicsOptions(substeps=2),
}
DEFAULT_SCENE = "fast"


def get(scene: Union[str, PhysicsOptions]) -> PhysicsOptions:
    """The options of a named scene (or the options given), else a ValueError
    listing the known names."""
    if isinstance(scene, PhysicsOptions):
        return scene
    if scene not in SCENES:
        raise ValueError(f"unknown physics scene {scene!r}; known: {', '.join(SCENES)}")
    return SCENES[scene]


def apply(options: PhysicsOptions, option) -> None:
    """Writes `options` into a scene's MJCF <option> element before it compiles."""
    option.timestep = options.timestep
    option.iterations = options.iterations
    option.ls_iterations = options.ls_iterations
    option.tolerance = options.tolerance
    option.noslip_iterations = options.noslip_iterations
