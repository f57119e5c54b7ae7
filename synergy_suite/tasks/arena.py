"""The relocate scene's table, floor, light and cameras (as in DAPG)."""

from dm_control import composer, mjcf

from synergy_suite.tasks import physics as physics_lib

TABLE_HALF_SIZE = 0.45
TABLE_TOP_Z = 0.0


class TableArena(composer.Arena):
    """A 0.9 m square table whose top is the plane z = 0."""

    def _build(self, name="table_arena"):
        # Built from scratch rather than composer's default arena XML, whose
        # floor and skybox would sit where DAPG's table scene has its own.
        self._mjcf_root = mjcf.RootElement(model=name)
        self._mjcf_root.compiler.angle = "radian"
        option = self._mjcf_root.option
        # The default physics scene; a task built around the arena writes its own.
        physics_lib.apply(physics_lib.get(physics_lib.DEFAULT_SCENE), option)
        # Not DAPG's Euler: explicit Euler inflates the spin of long thin bodies
        # (a flashlight struck by the arm spun up to 10^5 rad/s in free flight and
        # diverged in ~1 % of random episodes). implicitfast keeps it bounded.
        option.integrator = "implicitfast"
        visual = self._mjcf_root.visual
        visual.headlight.ambient = (0.3, 0.3, 0.3)
        visual.__getattr__("global").offwidth = 1280
        visual.__getattr__("global").offheight = 720

        asset = self._mjcf_root.asset
        asset.add("texture", name="skybox", type="skybox", builtin="gradient",
                  rgb1=(0.55, 0.65, 0.75), rgb2=(0.1, 0.1, 0.15), width=64, height=64)
        asset.add("texture", name="floor", type="2d", builtin="checker",
                  rgb1=(0.2, 0.3, 0.4), rgb2=(0.1, 0.2, 0.3), width=100, height=100)
        asset.add("material", name="floor", texture="floor", texrepeat=(10, 10))
        asset.add("material", name="table", rgba=(0.8, 0.78, 0.74, 1))
        asset.add("material", name="leg", rgba=(0.4, 0.4, 0.42, 1))

        worldbody = self._mjcf_root.worldbody
        worldbody.add("light", name="light", directional=False, diffuse=(0.7, 0.7, 0.7),
                      specular=(0.03, 0.03, 0.03), pos=(-1, -1, 4), dir=(1, 1, -4))
        worldbody.add("geom", name="floor", type="plane", size=(1.5, 1.5, 0.25),
                      pos=(0, 0, -1), material="floor", contype=1, conaffinity=0)
        self._table = worldbody.add(
            "geom", name="table", type="box",
            size=(TABLE_HALF_SIZE, TABLE_HALF_SIZE, 0.025), pos=(0, 0, TABLE_TOP_Z - 0.025),
            material="table", friction=(1, 0.005, 0.0001))
        for i, (x, y) in enumerate([(0.4, 0.4), (-0.4, 0.4), (0.4, -0.4), (-0.4, -0.4)]):
            worldbody.add("geom", name=f"leg_{i}", type="cylinder", size=(0.04, 0.5),
                          pos=(x, y, -0.501), material="leg", contype=0, conaffinity=0)
        worldbody.add("camera", name="fixed", pos=(0, -0.7, 0.7),
                      quat=(0.92388, 0.382683, 0, 0))
        worldbody.add("camera", name="front", pos=(0, -1.2, 1.2),
                      quat=(0.92388, 0.382683, 0, 0))
        worldbody.add("camera", name="side", pos=(1.0, 0.05, 0.45),
                      xyaxes=(0, 1, 0, -0.4, 0, 1))

    @property
    def table(self):
        return self._table
