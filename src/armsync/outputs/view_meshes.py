"""The link meshes of a URDF arm for :mod:`armsync.outputs.view`: geometry, placements, archetypes.

Pinocchio reads the URDF's visual geometry (``pin.buildGeomFromUrdf`` on the arm's own,
possibly reduced, model, so that locked joints stay where the arm has them) and loads
each mesh through coal (assimp). A mesh whose file rerun reads itself (STL, OBJ, glTF,
GLB) is logged as ``rr.Asset3D`` with the file's bytes; any other (the COLLADA ``.dae``
visual meshes of example-robot-data's UR and Z1 arms) as ``rr.Mesh3D`` with the vertices
and triangles that coal loaded. Geometric primitives (boxes, cylinders, spheres) are
left out: the arm's skeleton lines show those links.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from armsync.models.base import Array

Indices = npt.NDArray[np.uint32]

#: Mesh files that ``rr.Asset3D`` reads (suffix, lower case) and their media types.
ASSET_MEDIA_TYPES = {".stl": "model/stl", ".obj": "model/obj", ".glb": "model/gltf-binary",
                     ".gltf": "model/gltf+json"}


@dataclass(frozen=True)
class LinkMesh:
    """One visual mesh of an arm, in the frame of its geometry placement.

    ``path`` is the mesh file; ``scale`` the URDF's ``scale``; ``vertices`` (V, 3) and
    ``triangles`` (T, 3) the mesh as loaded (scale applied), for formats that rerun does
    not read; ``index`` the geometry's index in the geometry model.
    """

    name: str
    index: int
    path: Path
    scale: Array
    vertices: Array
    triangles: Indices

    @property
    def as_asset(self) -> bool:
        """Whether rerun reads :attr:`path` itself (``rr.Asset3D``)."""
        return self.path.suffix.lower() in ASSET_MEDIA_TYPES


@dataclass(frozen=True)
class ArmMeshes:
    """The visual meshes of a URDF arm with the Pinocchio models that place them."""

    model: Any
    geometry: Any
    meshes: list[LinkMesh]


def _package_dirs(urdf: Path) -> list[str]:
    """Folders where ``package://`` mesh URIs resolve: example-robot-data's, the URDF's."""
    from armsync.models.pinocchio_arm import robots_dir

    dirs = [urdf.parent, urdf.parent.parent]
    try:
        dirs.insert(0, robots_dir().parent.parent)  # .../share: package://example-robot-data
    except (ImportError, AttributeError, IndexError):
        pass
    return [str(d) for d in dirs if d.is_dir()]


def _reason(exc: Exception) -> str:
    """The line of a Pinocchio/coal error that says what failed (``message: ...``)."""
    lines = [ln.strip() for ln in str(exc).strip().splitlines()] or [type(exc).__name__]
    said = [ln.removeprefix("message:").strip() for ln in lines if ln.startswith("message:")]
    return said[0] if said else lines[0]


def _triangles(geometry: Any) -> Indices:
    """The triangle indices of a coal BVH mesh, shape ``(T, 3)``."""
    tris = [geometry.tri_indices(i) for i in range(int(geometry.num_tris))]
    return np.array([[t[0], t[1], t[2]] for t in tris], dtype=np.uint32).reshape(-1, 3)


def arm_meshes(arm: Any) -> tuple[ArmMeshes | None, str]:
    """The visual meshes of ``arm`` (a :class:`~armsync.models.pinocchio_arm.PinocchioArm`).

    Returns
    -------
    meshes : ArmMeshes or None
        None where the URDF's visual geometry cannot be loaded (a mesh file not found).
    note : str
        What was found, or why there are no meshes, for the user.
    """
    import pinocchio as pin

    from armsync.models.pinocchio_arm import resolve_urdf

    urdf = resolve_urdf(arm.urdf)
    try:
        geometry = pin.buildGeomFromUrdf(arm.model, str(urdf), pin.GeometryType.VISUAL,
                                         package_dirs=_package_dirs(urdf))
    except (ValueError, RuntimeError, OSError) as exc:
        return None, f"{arm.urdf}: no meshes ({_reason(exc)})"
    meshes = []
    for index, obj in enumerate(geometry.geometryObjects):
        path = Path(obj.meshPath) if obj.meshPath else None
        geom = obj.geometry
        if path is None or not path.is_file() or not hasattr(geom, "num_vertices"):
            continue  # a primitive shape: the skeleton shows it
        vertices: Array = np.zeros((0, 3), np.float32)
        triangles: Indices = np.zeros((0, 3), np.uint32)
        if path.suffix.lower() not in ASSET_MEDIA_TYPES:  # else the file itself is logged
            vertices = np.asarray(geom.vertices(), dtype=np.float32).reshape(-1, 3)
            triangles = _triangles(geom)
        meshes.append(LinkMesh(obj.name, index, path, np.asarray(obj.meshScale, float),
                               vertices, triangles))
    skipped = len(geometry.geometryObjects) - len(meshes)
    note = f"{arm.urdf}: {len(meshes)} meshes" + (f" ({skipped} primitive shapes left to the "
                                                   "skeleton)" if skipped else "")
    return ArmMeshes(arm.model, geometry, meshes), note


def placements(arm: ArmMeshes, q_frames: Array) -> tuple[Array, Array]:
    """World placements of each mesh at each row of ``q_frames``.

    Returns
    -------
    translation : ndarray, shape (F, G, 3)
    rotation : ndarray, shape (F, G, 3, 3)
        ``oMg`` of ``pin.updateGeometryPlacements`` for mesh ``g`` at frame ``f``.
    """
    import pinocchio as pin

    data, gdata = arm.model.createData(), arm.geometry.createData()
    F, G = len(q_frames), len(arm.meshes)
    p, R = np.zeros((F, G, 3)), np.zeros((F, G, 3, 3))
    for f, q in enumerate(q_frames):
        pin.updateGeometryPlacements(arm.model, data, arm.geometry, gdata, np.asarray(q, float))
        for g, mesh in enumerate(arm.meshes):
            placement = gdata.oMg[mesh.index]
            p[f, g], R[f, g] = placement.translation, placement.rotation
    return p, R


def mesh_archetype(rr: Any, mesh: LinkMesh, rgba: tuple[int, int, int, int]) -> list[Any]:
    """What to log (static) at a mesh's entity: ``Asset3D`` (plus its scale) or ``Mesh3D``."""
    if mesh.as_asset:
        asset = rr.Asset3D(contents=mesh.path.read_bytes(),
                           media_type=ASSET_MEDIA_TYPES[mesh.path.suffix.lower()],
                           albedo_factor=rgba)
        return [asset, rr.Transform3D(scale=mesh.scale)]
    return [rr.Mesh3D(vertex_positions=mesh.vertices, triangle_indices=mesh.triangles,
                      albedo_factor=rgba)]
