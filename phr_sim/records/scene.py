"""The geoms of a MuJoCo model, and the Foxglove messages built from a model: the scene
(``foxglove.SceneUpdate``) and every body's pose relative to its parent (``foxglove.FrameTransforms``,
encoded by :mod:`phr_sim.records.wire`).
"""

from __future__ import annotations

import dataclasses
from typing import Iterable, Sequence

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    Duration,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    TriangleListPrimitive,
    Vector3,
)

from phr_sim.records import wire
from phr_sim.records.common import body_names, quat_rotate, quat_wxyz_to_xyzw, time_ns


@dataclasses.dataclass(frozen=True)
class Geom:
    """One geom in its body's frame, in MuJoCo's terms (``size`` as in ``geom_size``)."""

    name: str
    body: int
    kind: str                 # plane, sphere, capsule, ellipsoid, cylinder, box, mesh
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]   # w, x, y, z
    rgba: tuple[float, float, float, float]
    vertices: np.ndarray | None = None        # mesh only: (m, 3), in the geom frame
    faces: np.ndarray | None = None           # mesh only: (f, 3) vertex indices


_DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)


#: Geoms whose name ends so are drawn whatever their group: the feet (collision spheres) are what
#: touches the ground.
ALWAYS_DRAWN_SUFFIX = "_foot"


def geoms_of(model, groups: Iterable[int] = (0, 1, 2)) -> list[Geom]:
    """The geoms of ``model`` in the given visibility ``groups`` (MuJoCo's viewer shows 0-2), and
    the feet (:data:`ALWAYS_DRAWN_SUFFIX`) in any group.

    Colour: the geom's ``rgba``, or its material's where the geom has a material and kept the
    default rgba (MuJoCo's own rule). Height fields and SDF geoms are left out.
    """
    import mujoco

    kinds = {
        mujoco.mjtGeom.mjGEOM_PLANE: "plane", mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
        mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule", mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
        mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder", mujoco.mjtGeom.mjGEOM_BOX: "box",
        mujoco.mjtGeom.mjGEOM_MESH: "mesh",
    }
    groups = set(int(g) for g in groups)
    default_rgba = np.isclose(model.geom_rgba, _DEFAULT_RGBA).all(axis=1).tolist()  # np.allclose, all geoms at once
    types, group_of, matid = model.geom_type.tolist(), model.geom_group.tolist(), model.geom_matid.tolist()
    rgbas, mat_rgba = model.geom_rgba.tolist(), model.mat_rgba.tolist()
    sizes, positions, quats = model.geom_size.tolist(), model.geom_pos.tolist(), model.geom_quat.tolist()
    out = []
    for i in range(model.ngeom):
        kind = kinds.get(types[i])
        name = model.geom(i).name or f"geom{i}"
        if kind is None or (group_of[i] not in groups and not name.endswith(ALWAYS_DRAWN_SUFFIX)):
            continue
        mat = matid[i]
        rgba = tuple(mat_rgba[mat] if mat >= 0 and default_rgba[i] else rgbas[i])
        vertices = faces = None
        if kind == "mesh":
            m = int(model.geom_dataid[i])
            va, vn = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
            fa, fn = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
            vertices = np.array(model.mesh_vert[va:va + vn], dtype=float)
            faces = np.array(model.mesh_face[fa:fa + fn], dtype=np.int64)
        out.append(Geom(name=name, body=int(model.geom_bodyid[i]), kind=kind, size=tuple(sizes[i]), pos=tuple(positions[i]),
                        quat=tuple(quats[i]), rgba=rgba, vertices=vertices, faces=faces))
    return out


# --------------------------------------------------------------------------------------------
# Foxglove messages built from a model
# --------------------------------------------------------------------------------------------

def timestamp(ns: int) -> Timestamp:
    """A Foxglove timestamp of ``ns`` nanoseconds (simulation time)."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return Timestamp(sec=sec, nsec=nsec)


def _vec(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _pose(pos, quat_wxyz) -> Pose:
    w, x, y, z = (float(c) for c in quat_wxyz)
    return Pose(position=_vec(pos), orientation=Quaternion(x=x, y=y, z=z, w=w))


def _color(rgba) -> Color:
    return Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def _primitives(g: Geom) -> dict[str, list]:
    """The Foxglove primitives of one geom, by the entity field they go in."""
    color, pose = _color(g.rgba), _pose(g.pos, g.quat)
    sx, sy, sz = g.size
    if g.kind == "box":
        return {"cubes": [CubePrimitive(pose=pose, size=_vec((2 * sx, 2 * sy, 2 * sz)), color=color)]}
    if g.kind == "plane":
        finite = sx > 0 and sy > 0
        return {"cubes": [CubePrimitive(pose=pose, size=_vec((2 * sx, 2 * sy, 1e-3)), color=color)] if finite else []}
    if g.kind in ("sphere", "ellipsoid"):
        size = (2 * sx,) * 3 if g.kind == "sphere" else (2 * sx, 2 * sy, 2 * sz)
        return {"spheres": [SpherePrimitive(pose=pose, size=_vec(size), color=color)]}
    if g.kind in ("cylinder", "capsule"):
        out = {"cylinders": [CylinderPrimitive(pose=pose, size=_vec((2 * sx, 2 * sx, 2 * sy)), bottom_scale=1.0,
                                               top_scale=1.0, color=color)], "spheres": []}
        if g.kind == "capsule":
            axis = quat_rotate(np.asarray(g.quat), np.array([0.0, 0.0, sy]))
            out["spheres"] = [SpherePrimitive(pose=_pose(np.asarray(g.pos) + sign * axis, g.quat),
                                              size=_vec((2 * sx,) * 3), color=color) for sign in (1.0, -1.0)]
        return out
    if g.kind == "mesh":
        return {"triangles": [TriangleListPrimitive(pose=pose, points=[Point3(x=x, y=y, z=z) for x, y, z in g.vertices.tolist()],
                                                    color=color, indices=[int(i) for i in g.faces.ravel()])]}
    return {}  # pragma: no cover - geoms_of returns only the kinds above


def scene_from_model(model, t: float = 0.0, groups: Iterable[int] = (0, 1, 2)) -> SceneUpdate:
    """A ``foxglove.SceneUpdate`` with the geoms of ``model``: one entity per body, at time ``t`` (s).

    Each entity is frame-locked to its body's frame (the ``/tf`` child frame of the same name),
    its primitives posed in that frame. Boxes become cubes, spheres and ellipsoids spheres,
    cylinders cylinders, capsules a cylinder plus two end spheres (Foxglove has no capsule),
    meshes triangle lists; a finite plane becomes a thin cube, an infinite one is left to the
    3D panel's grid.
    """
    names = body_names(model)
    fields: dict[int, dict[str, list]] = {}
    for g in geoms_of(model, groups):
        entity = fields.setdefault(g.body, {"cubes": [], "spheres": [], "cylinders": [], "triangles": []})
        for key, prims in _primitives(g).items():
            entity[key].extend(prims)
    stamp = timestamp(time_ns(t))
    return SceneUpdate(entities=[
        SceneEntity(timestamp=stamp, frame_id=names[b], id=f"geoms/{names[b]}", lifetime=Duration(sec=0, nsec=0),
                    frame_locked=True, **fields[b])
        for b in sorted(fields)])


class TransformEncoder:
    """The ``foxglove.FrameTransforms`` of one model, encoded (:mod:`phr_sim.records.wire`): every
    body but the world, each relative to its parent body (``parent_frame_id`` the parent's name,
    ``world`` for the root), the frame's time on each."""

    def __init__(self, model):
        self.model = model
        names = body_names(model)
        parent = np.asarray(model.body_parentid)
        self.pairs = [(names[parent[b]], names[b]) for b in range(1, len(names))]
        # FrameTransform: 1 timestamp, 2 parent_frame_id, 3 child_frame_id, 4 translation (Vector3
        # x y z = 1 2 3), 5 rotation (Quaternion x y z w = 1 2 3 4); FrameTransforms: 1 transforms.
        self.layout = wire.RepeatedLayout(
            entries=1, heads=tuple(wire.string(2, p) + wire.string(3, c) for p, c in self.pairs),
            groups=(wire.Group((1, 2, 3), message=4), wire.Group((1, 2, 3, 4), message=5)), entry_stamp=1)

    def messages(self, ns: Sequence[int], pos, quat) -> list[bytes]:
        """One encoded message per frame: the bodies' poses relative to their parents
        (:func:`phr_sim.records.common.body_local_poses`), ``pos`` (frames, nbody, 3) and ``quat``
        (frames, nbody, 4, w first), at times ``ns``."""
        values = np.concatenate([pos[:, 1:], quat_wxyz_to_xyzw(quat[:, 1:])], axis=2)  # x y z | qx qy qz qw
        return self.layout.encode_many(ns, values)
