"""Environments that misbehave on purpose, for testing executors."""

import dataclasses
import os

from synergy_suite.agents import point_mass


class _CrashOnce(point_mass.PointMass):
    def __init__(self, marker, horizon):
        super().__init__(horizon)
        self._marker, self._resets = marker, 0

    def reset(self):
        self._resets += 1
        if self._resets == 2 and not os.path.exists(self._marker):
            open(self._marker, "w").close()
            os._exit(13)  # the whole actor process dies, mid-iteration
        return super().reset()


@dataclasses.dataclass(frozen=True)
class CrashOnceFactory:
    """A PointMass whose actor process dies at its 2nd episode, once per marker file."""
    marker: str
    horizon: int = 20

    def __call__(self):
        return _CrashOnce(self.marker, self.horizon)
