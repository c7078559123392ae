"""Our BVH forward kinematics agrees with Blender's own BVH importer (docs/CONVENTIONS.md)."""

from __future__ import annotations

import lzma

import numpy as np
import pytest

from model_runtime.data.bvh import forward_kinematics, read_bvh

pytestmark = pytest.mark.bpy


@pytest.mark.parametrize("clip", ["02/02_01", "60/60_04"])
def test_fk_matches_blender_bvh_import(bpy_factory, shared_dir, tmp_path, clip):
    bpy = bpy_factory
    folder = "cmu_more" if clip.startswith("60") else "cmu_daz_bvh"
    src = shared_dir / "data" / folder / "bvh" / f"{clip}.bvh.xz"
    plain = tmp_path / "clip.bvh"
    with lzma.open(src, "rt") as f:
        plain.write_text(f.read())
    bpy.ops.import_anim.bvh(filepath=str(plain), global_scale=0.01)  # default axes: -Z fwd, Y up
    ob = bpy.context.object
    bvh = read_bvh(src)
    ours = forward_kinematics(bvh)  # (F, J, 3) metres, Z up
    assert len(ob.pose.bones) == sum(not e for e in bvh.is_end_site)
    for frame in (0, 1, bvh.n_frames // 2, bvh.n_frames - 1):
        bpy.context.scene.frame_set(frame + 1)  # the importer starts at frame 1
        for pb in ob.pose.bones:
            head = np.array(ob.matrix_world @ pb.head)
            np.testing.assert_allclose(head, ours[frame, bvh.index(pb.name)], atol=1e-5)
