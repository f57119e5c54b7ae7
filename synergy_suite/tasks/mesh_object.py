"""A user's mesh as a picklable object description: what actors and configs carry.

Why not the prop itself: a composer entity belongs to one model and cannot cross a
process boundary, and a run must notice when the file it was trained on changed.
A MeshObject holds the file's path, how to read it (scale, mass or density, a name)
and the SHA-256 of its content; every process builds its own prop from it (the
convex parts come from the cache), and a file whose content no longer matches is
refused with the path named.
"""

import dataclasses
import hashlib
import pathlib
import re
from typing import Optional

from synergy_suite.tasks import objects, props


def _content_hash(path: pathlib.Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as e:
        raise props.MeshError(f"{path}: cannot read the file ({e.strerror or e})") from e


@dataclasses.dataclass(frozen=True)
class MeshObject:
    path: str
    scale: float = 1.0
    mass: Optional[float] = None  # kg; None: density x volume
    density: Optional[float] = None  # kg/m^3; None: MeshProp's default
    name: Optional[str] = None  # None: the file's stem
    content_hash: str = ""  # SHA-256 of the file; "" until `describe` fills it

    @classmethod
    def describe(cls, path, scale: float = 1.0, mass: Optional[float] = None,
                 density: Optional[float] = None, name: Optional[str] = None) -> "MeshObject":
        """The description of `path`, checked by building its prop once (a MeshError
        names the file and the problem)."""
        path = pathlib.Path(path).expanduser().resolve()
        described = cls(str(path), scale, mass, density, name, _content_hash(path))
        described.make_prop()
        return described

    @property
    def label(self) -> str:
        """The object's name in task names, workdirs and bundles."""
        label = self.name or pathlib.Path(self.path).stem
        label = re.sub(r"[^A-Za-z0-9_]+", "_", label).strip("_").lower() or "mesh"
        if label in objects.NAMES:
            raise ValueError(f"{self.path}: the name {label!r} is a built-in object's; "
                             "give another (--name)")
        return label

    @property
    def task_name(self) -> str:
        return f"relocate_{self.label}"

    def make_prop(self) -> props.MeshProp:
        """A fresh prop of this mesh (one per task)."""
        if self.content_hash and _content_hash(pathlib.Path(self.path)) != self.content_hash:
            raise props.MeshError(f"{self.path}: the file changed since this object was "
                                  "described (its content hash differs); describe it again "
                                  "or use another workdir")
        return props.MeshProp.from_file(self.path, scale=self.scale, mass=self.mass,
                                        density=self.density, name=self.label)


def rest_report(mesh: MeshObject) -> str:
    """One line on how `mesh` will lie on the table, printed before anything is built."""
    return (f"{mesh.label}: {mesh.make_prop().describe_rest()} (the stable pose nearest the "
            "file's orientation: turn the file to change it)")


def from_dict(fields) -> Optional[MeshObject]:
    """A MeshObject from `dataclasses.asdict` of one (None stays None)."""
    return None if fields is None else MeshObject(**fields)
