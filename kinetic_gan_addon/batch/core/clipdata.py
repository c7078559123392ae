"""Everything of a clip except its pixels: cameras, labels, joint files, NTU skeletons (no bpy).

:func:`clip_cameras` places each view of a plan item around the clip's motion;
:func:`write_clip_data` writes ``labels.json``, ``joints3d.npy``, ``joints2d_C…npy`` (+ in-frame
flags) and ``S…C….skeleton`` into a staging folder (the caller renames them into place).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...deps import model_runtime
from . import channels, files, raster
from .cameras import opencv_to_kinect, project, to_camera
from .motion import ModelInfo
from .plan import CameraPlan, Floor, PlanItem
from .spec import Spec

LABELS_VERSION = 1
SPINE_BASE = 0


@dataclass(frozen=True)
class View:
    camera: CameraPlan
    K: np.ndarray  # (3, 3)
    extrinsics: np.ndarray  # (T, 4, 4) world→camera per frame, OpenCV
    name: str  # sample name S…C…P…R…A…

    @property
    def extrinsic(self) -> np.ndarray:
        """What projection uses: ``(4, 4)`` for a static camera, else ``(T, 4, 4)``."""
        return self.extrinsics if self.camera.moves else self.extrinsics[0]


def mean_root(joints: np.ndarray) -> np.ndarray:
    """``(3,)`` the clip's mean SpineBase position: what cameras aim at and occluders stand
    around."""
    return joints[:, SPINE_BASE].mean(axis=0)


def occluder_labels(item: PlanItem, joints: np.ndarray) -> list[dict]:
    """The ``occluders`` record of ``labels.json``: each box's footprint centre (world metres),
    size (width, thickness, height), turn about +Z, colour and the camera it was placed towards."""
    root = mean_root(joints)
    return [
        {"centre": [round(float(v), 6) for v in o.centre(root)], "size": list(o.size),
         "yaw_deg": round(o.azimuth + o.yaw, 6), "rgb": list(o.rgb),
         "toward_camera": o.toward_camera}
        for o in item.occluders
    ]  # fmt: skip


def clip_cameras(item: PlanItem, joints: np.ndarray, resolution) -> list[View]:
    """Cameras aimed at ``height`` m over the clip's mean SpineBase position (moving over the
    clip when the camera has orbit, dolly or shake: ``CameraPlan.extrinsics``)."""
    root = mean_root(joints)
    views = []
    for cam in item.cameras:
        target = np.array([root[0], root[1], cam.height])
        ext = cam.extrinsics(target, len(joints), item.fps)
        views.append(View(cam, cam.K(*resolution), ext, item.video_name(cam)))
    return views


def _camera_label(v: View) -> dict:
    out = {
        "name": v.name,
        "index": v.camera.index,
        "azimuth": v.camera.azimuth,
        "elevation": v.camera.elevation,
        "distance": v.camera.distance,
        "height": v.camera.height,
        "focal_length_mm": v.camera.focal_length,
        "sensor_width_mm": v.camera.sensor_width,
        "K": v.K.tolist(),
        "extrinsics": v.extrinsics.tolist(),
    }
    if v.camera.moves:  # recorded only for moving cameras: static labels are as they were
        c = v.camera
        out["motion"] = {"orbit_deg": c.orbit, "dolly_m": c.dolly, "shake_deg": c.shake,
                         "shake_hz": c.shake_hz, "shake_phase_rad": list(c.shake_phase)}  # fmt: skip
    return out


def _lighting_label(item: PlanItem, engine: str) -> dict:
    lit = item.lighting
    out = {"sun_strength": lit.sun_strength, "sun_azimuth": lit.sun_azimuth,
           "sun_elevation": lit.sun_elevation, "background_rgb": list(lit.background)}  # fmt: skip
    if lit.sun_temperature != 6500.0:  # recorded only when the sun is not white
        out["sun_temperature_k"] = lit.sun_temperature
        out["sun_rgb"] = list(lit.sun_rgb)
    if lit.hdri_for(engine):  # what lit and backed the render
        out["hdri"] = {"name": lit.hdri, "strength": lit.hdri_strength,
                       "rotation_deg": lit.hdri_rotation}  # fmt: skip
    f = item.floor
    if f != Floor():  # a drawn floor (the plain grey one is not recorded)
        out["floor"] = {"pattern": f.pattern, "tile_m": f.tile, "rgb": [list(c) for c in f.colours],
                        "jitter": f.jitter, "seed": f.seed}  # fmt: skip
    return out


def _segments(item: PlanItem, info: ModelInfo) -> list[dict]:
    segs = item.segments or ((item.class_id, item.frames),)
    out, start = [], 0
    for c, n in segs:
        out.append({"class_id": int(c), "class_name": info.class_names[c], "start": start,
                    "end": start + int(n)})  # fmt: skip
        start += int(n)
    return out


def labels(
    item: PlanItem, spec: Spec, info: ModelInfo, views: list[View], character: dict, engine: str
) -> dict:
    w, h = spec.render.resolution
    lab = {
        "version": LABELS_VERSION,
        **item.identity(),
        "model": {
            "id": info.model_id,
            "hash": info.model_hash,
            "backend": info.backend,
            "fps": info.fps,
            "t_size": info.t_size,
        },
        "fps": item.fps,
        "frames": item.frames,
        # [start, end) frames of each action of an untrimmed clip ([motion] sequences)
        "segments": _segments(item, info),
        "resolution": [w, h],
        "character": character,
        "lighting": _lighting_label(item, engine),
        "engine": engine,
        "engine_requested": spec.render.engine,
        "camera_convention": "opencv: x right, y down, z forward; pixel centres at integers",
        "cameras": [_camera_label(v) for v in views],
    }
    out = spec.outputs
    if out.masks or out.depth or out.visibility:  # recorded only when asked for
        lab["channels"] = channels.describe(out.masks, out.depth, out.visibility)
    return lab


def skeleton_text(
    joints: np.ndarray,
    view: View,
    uv: np.ndarray,
    in_frame: np.ndarray,
    path: str,
    pixels: str = "kinect",
    visibility: np.ndarray | None = None,
) -> str:
    """NTU ``.skeleton`` text: Kinect camera metres (x to the camera's left, y up, z forward)
    and pixel coordinates as both depth and colour coordinates. A joint's tracking state is 2
    (tracked) in the image, 0 outside it; with ``visibility`` codes ``(T, 25)``
    (:mod:`.channels`), a hidden joint in the image is 1 (inferred), as a Kinect reports it.

    ``pixels = "kinect"``: those of the horizontally mirrored image a Kinect delivers, as in real
    NTU files (``W − 1 − u``; x grows with colorX); ``"video"``: ``uv``, the pixels of this
    render's video."""
    kinect = opencv_to_kinect(to_camera(joints, view.extrinsic))
    if pixels == "kinect":
        px = model_runtime.camera_to_pixels(kinect, view.K)
    elif pixels == "video":
        px = np.asarray(uv, dtype=np.float64)
    else:
        raise ValueError(f"{path}: pixels must be 'kinect' or 'video', got {pixels!r}")
    frames = []
    for t in range(len(joints)):
        body = model_runtime.body_from_xyz(kinect[t], body_id=1)
        body.joints[:, 3:5] = px[t]
        body.joints[:, 5:7] = px[t]
        state = np.where(in_frame[t], 2.0, 0.0)
        if visibility is not None:
            state[in_frame[t] & (visibility[t] != raster.VISIBLE)] = 1.0
        body.joints[:, 11] = state
        frames.append([body])
    return model_runtime.format_skeleton(frames, path)


def write_clip_data(
    stage: Path,
    item: PlanItem,
    spec: Spec,
    info: ModelInfo,
    joints: np.ndarray,
    views: list[View],
    character: dict,
    engine: str,
    rig_joints: np.ndarray | None = None,
    drawn=None,
    visibility=None,
) -> list[str]:
    """Write the clip's label files into ``stage``; returns their names. ``drawn``: the
    :class:`motion.Drawn` the joints come from (its seed and redraw count are recorded);
    ``visibility(i)``: view ``i``'s ``(T, 25)`` visibility codes or None (the ``.skeleton``
    tracking states use them)."""
    w, h = spec.render.resolution
    names = []
    lab = labels(item, spec, info, views, character, engine)
    (p,) = model_runtime.check(joints)
    lab["plausibility"] = {
        "max_reach_m": round(p.reach.metres, 4),  # farthest joint from the pelvis (SpineBase)
        "frame": p.reach.frame,
        "joint": p.reach.joint,
        # the pelvis's lowest height above its frame's lowest joint, and where
        "min_pelvis_m": round(p.sink.metres, 4),
        "pelvis_frame": p.sink.frame,
        "implausible": p.implausible,
        "redraws": drawn.redraws if drawn is not None else 0,
        "motion_seed": drawn.motion_seed if drawn is not None else item.seed,
    }
    if item.occluders:  # recorded only for clips that have them
        lab["occluders"] = occluder_labels(item, joints)
    files.write_json(stage / "labels.json", lab, False)
    names.append("labels.json")
    files.write_npy(stage / "joints3d.npy", joints.astype(np.float32), False)
    names.append("joints3d.npy")
    files.write_npy(stage / "labels_per_frame.npy", item.frame_classes(), False)
    names.append("labels_per_frame.npy")
    if rig_joints is not None:
        files.write_npy(stage / "rig_joints3d.npy", rig_joints.astype(np.float32), False)
        names.append("rig_joints3d.npy")
    for i, view in enumerate(views):
        uv, in_frame, _ = project(joints, view.K, view.extrinsic, w, h)
        c = f"C{view.camera.index:03d}"
        files.write_npy(stage / f"joints2d_{c}.npy", uv.astype(np.float32), False)
        files.write_npy(stage / f"joints2d_{c}_inframe.npy", in_frame, False)
        names += [f"joints2d_{c}.npy", f"joints2d_{c}_inframe.npy"]
        if rig_joints is not None:
            ruv, rin, _ = project(rig_joints, view.K, view.extrinsic, w, h)
            files.write_npy(stage / f"rig_joints2d_{c}.npy", ruv.astype(np.float32), False)
            files.write_npy(stage / f"rig_joints2d_{c}_inframe.npy", rin, False)
            names += [f"rig_joints2d_{c}.npy", f"rig_joints2d_{c}_inframe.npy"]
        if spec.outputs.skeleton:
            fname = f"{view.name}.skeleton"
            codes = visibility(i) if visibility is not None else None
            text = skeleton_text(
                joints, view, uv, in_frame, fname, spec.outputs.skeleton_pixels, codes
            )
            files.write_bytes(stage / fname, text.encode("ascii"), False)
            names.append(fname)
    return names
