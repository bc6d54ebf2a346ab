"""The world's geoms as shapes a viewer can draw, and where each one is at a step.

A rerun timeline draws the arm, fingers, table, prism and cube from MuJoCo's own model: meshes with
their triangles, boxes and cylinders with their sizes, each in its material's colour. The shapes are
fixed in their geom's frame, so a recording sends them once and then only each moving geom's pose.
"""

import dataclasses
from typing import List, Optional, Tuple

import mujoco
import numpy as np

KINDS = {int(mujoco.mjtGeom.mjGEOM_PLANE): 'plane', int(mujoco.mjtGeom.mjGEOM_SPHERE): 'sphere',
         int(mujoco.mjtGeom.mjGEOM_CAPSULE): 'capsule', int(mujoco.mjtGeom.mjGEOM_CYLINDER): 'cylinder',
         int(mujoco.mjtGeom.mjGEOM_BOX): 'box', int(mujoco.mjtGeom.mjGEOM_MESH): 'mesh'}


@dataclasses.dataclass(frozen=True)
class Shape:
    """One visible geom, in its own frame (MuJoCo's `geom_size` conventions: half sizes, radii)."""
    geom_id: int
    name: str  # The geom's MJCF name, e.g. 'jaco_arm/link_1' or 'prism/prism'.
    kind: str  # One of KINDS' values.
    size: np.ndarray  # MuJoCo's geom_size.
    rgba: np.ndarray  # In [0, 1]: the material's colour (times its texture's mean), else the geom's.
    moving: bool  # On a body that can move (not the world body).
    vertices: Optional[np.ndarray] = None  # Meshes: (V, 3) in the geom's frame,
    triangles: Optional[np.ndarray] = None  # (F, 3) vertex indices,
    normals: Optional[np.ndarray] = None  # and (V, 3) unit vertex normals.


def _vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Each vertex's normal: the area-weighted mean of its triangles' normals, for smooth shading."""
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    face_normals = np.cross(b - a, c - a)
    normals = np.zeros_like(vertices)
    for i in range(3):
        np.add.at(normals, triangles[:, i], face_normals)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(length > 0, length, 1.0)


def _colour(model, geom: int) -> np.ndarray:
    """The geom's colour as MuJoCo draws it on average: its material's, tinted by the material's
    texture's mean colour (a viewer that draws no textures still shows the table's wood)."""
    material = int(model.geom_matid[geom])
    if material < 0:
        return np.array(model.geom_rgba[geom], dtype=np.float64)
    rgba = np.array(model.mat_rgba[material], dtype=np.float64)
    texture = int(np.max(model.mat_texid[material]))  # The texture of any role (rgb) the material has.
    if texture >= 0 and model.tex_nchannel[texture] >= 3:
        start = int(model.tex_adr[texture])
        channels = int(model.tex_nchannel[texture])
        size = int(model.tex_width[texture] * model.tex_height[texture]) * channels
        pixels = np.asarray(model.tex_data[start:start + size], dtype=np.float64).reshape(-1, channels)
        rgba[:3] *= pixels[:, :3].mean(axis=0) / 255.0
    return rgba


def shapes(physics) -> List[Shape]:
    """Every visible geom of `physics`' model (alpha above 0, of a kind a viewer can draw)."""
    model = physics.model
    result = []
    for g in range(model.ngeom):
        kind = KINDS.get(int(model.geom_type[g]))
        rgba = _colour(model, g)
        if kind is None or rgba[3] <= 0:
            continue
        mesh = {}
        if kind == 'mesh':
            m = int(model.geom_dataid[g])
            start, count = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
            first, faces = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
            vertices = np.array(model.mesh_vert[start:start + count], dtype=np.float64)
            triangles = np.array(model.mesh_face[first:first + faces], dtype=np.int64)
            mesh = dict(vertices=vertices, triangles=triangles, normals=_vertex_normals(vertices, triangles))
        result.append(Shape(geom_id=g, name=model.id2name(g, 'geom') or f'geom_{g}', kind=kind,
                            size=np.array(model.geom_size[g], dtype=np.float64), rgba=rgba,
                            moving=int(model.geom_bodyid[g]) != 0, **mesh))
    return result


def poses(physics, geom_ids: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The world positions (G, 3) and rotation matrices (G, 3, 3) of the geoms `geom_ids` now."""
    data = physics.data
    return (np.array(data.geom_xpos[geom_ids], dtype=np.float64),
            np.array(data.geom_xmat[geom_ids], dtype=np.float64).reshape(-1, 3, 3))
