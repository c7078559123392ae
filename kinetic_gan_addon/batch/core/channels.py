"""The opt-in label channels of a clip (no bpy): person masks, depth maps and per-joint
visibility, from the scene's triangles of every frame (:mod:`.raster`).

Files, per camera, in the clip folder (``<sample>`` is the video's name ``S…C…P…R…A…``):

- ``<sample>_mask/NNNNNN.png`` (``[outputs] masks``): 8-bit grey object index per pixel,
  :data:`PERSON` where the person is, :data:`FLOOR` the floor, :data:`OTHER` anything else
  (occluders, a user scene's other meshes), 0 nothing;
- ``<sample>_depth/NNNNNN.png`` (``[outputs] depth``): 16-bit grey, millimetres along the optical
  axis (the camera's ``z``), 0 where nothing is;
- ``visibility_C001.npy`` (``[outputs] visibility``): ``(T, 25)`` uint8 codes of
  :data:`.raster.VISIBILITY_CODES` for the labelled joints (those of ``joints2d_C001.npy``).

Frame files are numbered from 1, like the renderer's PNG frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import files, png, raster
from .cameras import project, to_camera

PERSON, FLOOR, OTHER = 1, 2, 3
# A joint's body part has its surface about this far around it, from the nearest vertex of the
# person's mesh (x 1.5 for flat cross-sections, + 2 cm); see raster.joint_visibility.
RADIUS_SCALE, RADIUS_PAD = 1.5, 0.02


def mask_folder(sample: str) -> str:
    return f"{sample}_mask"


def depth_folder(sample: str) -> str:
    return f"{sample}_depth"


def visibility_name(camera_index: int) -> str:
    return f"visibility_C{camera_index:03d}.npy"


def describe(masks: bool, depth: bool, visibility: bool) -> dict:
    """The ``channels`` record of ``labels.json``: what each opt-in channel holds."""
    out = {}
    if masks:
        out["masks"] = {"folder": "<sample>_mask", "png": "8-bit grey",
                        "ids": {"none": 0, "person": PERSON, "floor": FLOOR, "other": OTHER}}  # fmt: skip
    if depth:
        out["depth"] = {"folder": "<sample>_depth", "png": "16-bit grey",
                        "unit": "mm along the optical axis (camera z)", "none": 0}  # fmt: skip
    if visibility:
        out["visibility"] = {"file": "visibility_C<camera>.npy", "shape": "(T, 25) uint8",
                             "codes": {str(k): v for k, v in raster.VISIBILITY_CODES.items()}}  # fmt: skip
    return out


def joint_radii(joints: np.ndarray, person_vertices: np.ndarray) -> np.ndarray:
    """``(V,)`` surface distance around each joint: from ``joints (V, 3)`` to the nearest of the
    person's ``(N, 3)`` vertices (same frame, world metres), scaled and padded."""
    if not len(person_vertices):
        return np.full(len(joints), RADIUS_PAD)
    d2 = ((joints[:, None, :] - person_vertices[None, :, :]) ** 2).sum(-1)
    return RADIUS_SCALE * np.sqrt(d2.min(axis=1)) + RADIUS_PAD


@dataclass
class ChannelWriter:
    """Collects one clip's channels frame by frame; :meth:`add_frame` writes that frame's
    images into the staging folder at once, :meth:`finish` the visibility arrays."""

    stage_dir: Path
    views: list  # clipdata.View
    joints: np.ndarray  # (T, 25, 3) the labelled joints, world metres
    resolution: tuple[int, int]
    masks: bool = False
    depth: bool = False
    visibility: bool = False
    names: list[str] = field(default_factory=list)
    _codes: list = field(default_factory=list)

    def __post_init__(self):
        t = len(self.joints)
        self._codes = [np.zeros((t, self.joints.shape[1]), np.uint8) for _ in self.views]
        for view in self.views:
            for on, folder in ((self.masks, mask_folder), (self.depth, depth_folder)):
                if on:
                    (self.stage_dir / folder(view.name)).mkdir()

    @property
    def wanted(self) -> bool:
        return self.masks or self.depth or self.visibility

    def add_frame(self, t: int, tris: np.ndarray, ids: np.ndarray, person: np.ndarray) -> None:
        """Frame ``t`` (0-based): ``tris (F, 3, 3)`` world triangles with object ids ``(F,)`` and
        the person's ``(N, 3)`` world vertices."""
        w, h = self.resolution
        radius = joint_radii(self.joints[t], person) if self.visibility else None
        for c, view in enumerate(self.views):
            ext = view.extrinsics[t]
            depth, index = raster.rasterize(to_camera(tris, ext), ids, view.K, w, h)
            name = f"{t + 1:06d}.png"
            if self.masks:
                self._write(Path(mask_folder(view.name)) / name, index.astype(np.uint8))
            if self.depth:
                self._write(Path(depth_folder(view.name)) / name, raster.depth_to_png16(depth))
            if self.visibility:
                uv, _, cam = project(self.joints[t][None], view.K, ext, w, h)
                self._codes[c][t] = raster.joint_visibility(
                    uv[0], cam[0, :, 2], depth, index, PERSON, radius
                )

    def _write(self, rel: Path, image: np.ndarray) -> None:
        files.write_bytes(self.stage_dir / rel, png.encode(image), sync=False)
        self.names.append(rel.as_posix())

    def finish(self) -> list[str]:
        """Write the visibility arrays; returns every file name written (relative)."""
        if self.visibility:
            for view, codes in zip(self.views, self._codes):
                name = visibility_name(view.camera.index)
                files.write_npy(self.stage_dir / name, codes)
                self.names.append(name)
        return self.names

    def codes(self, camera: int) -> np.ndarray | None:
        """``(T, 25)`` visibility codes of view ``camera`` (None when visibility is off)."""
        return self._codes[camera] if self.visibility else None
