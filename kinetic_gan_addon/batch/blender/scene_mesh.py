"""The scene's triangles as Blender evaluates them in the current frame (bpy), for the label
channels of :mod:`.channels`: every visible mesh object, deformed, in world metres."""

import bpy
import numpy as np

from ..core.channels import FLOOR, OTHER, PERSON


def descends_from(obj, root) -> bool:
    while obj is not None:
        if obj == root:
            return True
        obj = obj.parent
    return False


def _triangles(obj, depsgraph) -> tuple[np.ndarray, np.ndarray]:
    """``(F, 3, 3)`` world triangles of ``obj`` as evaluated (modifiers, armature deformation)
    and its ``(N, 3)`` world vertices."""
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    try:
        mesh.calc_loop_triangles()
        co = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
        tri = np.empty(len(mesh.loop_triangles) * 3, np.int32)
        mesh.loop_triangles.foreach_get("vertices", tri)
        m = np.array(ev.matrix_world, np.float64)
    finally:
        ev.to_mesh_clear()
    world = co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]
    return world[tri.reshape(-1, 3)], world


def scene_triangles(scene, person_root, floor=None):
    """``(tris (F, 3, 3), ids (F,), person_vertices (N, 3))`` of the current frame.

    ``person_root``: the character's armature; its mesh descendants are the person
    (:data:`.channels.PERSON`), ``floor`` is :data:`.channels.FLOOR`, every other visible mesh
    :data:`.channels.OTHER`."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    parts, ids, person = [], [], []
    for obj in scene.objects:
        if obj.type != "MESH" or obj.hide_render or not obj.visible_get():
            continue
        tris, verts = _triangles(obj, depsgraph)
        if not len(tris):
            continue
        if descends_from(obj, person_root):
            kind = PERSON
            person.append(verts)
        else:
            kind = FLOOR if obj == floor else OTHER
        parts.append(tris)
        ids.append(np.full(len(tris), kind, np.int32))
    if not parts:
        return np.zeros((0, 3, 3)), np.zeros(0, np.int32), np.zeros((0, 3))
    verts = np.concatenate(person) if person else np.zeros((0, 3))
    return np.concatenate(parts), np.concatenate(ids), verts
