"""PYSKL / MMAction2 skeleton annotation files (numpy + pickle, no bpy).

Both tools read a pickled dict ``{"split": {name: [frame_dir, …]}, "annotations": [dict, …]}``
(the format of their ``ntu60_hrnet.pkl`` / ``ntu60_3danno.pkl``), one annotation per video:
``frame_dir`` (the sample name), ``label`` (class id), ``img_shape`` and ``original_shape``
``(H, W)``, ``total_frames``, ``keypoint`` ``(M, T, V, C)`` float32 and, for 2-D,
``keypoint_score`` ``(M, T, V)`` float32. Here M = 1 and V = 25 (NTU order).

- ``pyskl_2d.pkl``: pixel coordinates (OpenCV, as ``joints2d_C….npy``); the score is 1 for a
  joint inside the image and in front of the camera, else 0.
- ``pyskl_3d.pkl``: Kinect-style camera coordinates in metres (x left, y up, z forward), as in
  the ``.skeleton`` files; no score.

Splits, named as in PYSKL's NTU files so that its stock configs find them:

- ``train`` / ``val`` by a hash of the clip name (every camera of a clip in the same split,
  ``val`` ≈ ``dataset.val_fraction``); with two or more clips and a fraction above 0 neither is
  empty (:func:`val_clips`).
- ``xsub_train`` / ``xsub_val``: the same clips. NTU's cross-subject split keeps a performer's
  samples on one side by its list of training performers; here every clip is P001 (one
  character), which that list would put wholly into training, while each clip is its own draw
  of the generator — the clip split is what keeps a motion out of both sides.
- ``xview_train`` / ``xview_val`` when there is more than one camera: camera 1 held out, the
  rest for training (NTU's cross-view protocol as PYSKL's and 2s-AGCN's preprocessing apply it).
The files are pickles — load them only from data sets you trust, as with any pickle.
"""

import hashlib
import json
import pickle
from pathlib import Path

import numpy as np

from . import files
from .cameras import opencv_to_kinect, to_camera

FILE_2D = "pyskl_2d.pkl"
FILE_3D = "pyskl_3d.pkl"


XVIEW_VAL_CAMERA = 1


def _unit_hash(clip: str) -> float:
    return int.from_bytes(hashlib.sha256(clip.encode()).digest()[:8], "big") / 2**64


def is_val(clip: str, fraction: float) -> bool:
    return _unit_hash(clip) < fraction


def val_clips(clips: list[str], fraction: float) -> set[str]:
    """The clips of the ``val`` split: those whose name hashes under ``fraction``. With two or
    more clips and ``fraction > 0`` it holds at least one clip and never all of them (the clip
    with the lowest hash is moved in, or the one with the highest out)."""
    val = {c for c in clips if is_val(c, fraction)}
    if len(set(clips)) >= 2 and fraction > 0:
        ranked = sorted(set(clips), key=_unit_hash)
        if not val:
            val = {ranked[0]}
        elif len(val) == len(ranked):
            val.discard(ranked[-1])
    return val


def build(out_dir: Path, clips: list[str], val_fraction: float) -> tuple[dict, dict]:
    """The 2-D and 3-D annotation dicts for the finished clips ``clips`` (in this order)."""
    ann2d, ann3d = [], []
    split = {k: [] for k in ("train", "val", "xsub_train", "xsub_val", "xview_train", "xview_val")}
    val = val_clips(clips, val_fraction)
    for clip in clips:
        folder = Path(out_dir) / "clips" / clip
        labels = json.loads((folder / "labels.json").read_text("utf-8"))
        joints = np.load(folder / "joints3d.npy").astype(np.float64)
        w, h = labels["resolution"]
        cams = labels["cameras"]
        frame_labels = np.load(folder / "labels_per_frame.npy")
        for cam in cams:
            c = f"C{cam['index']:03d}"
            uv = np.load(folder / f"joints2d_{c}.npy")
            flag = np.load(folder / f"joints2d_{c}_inframe.npy")
            ext = np.array(cam["extrinsics"])  # (T, 4, 4): a camera may move
            ext = ext[0] if (ext == ext[:1]).all() else ext
            kinect = opencv_to_kinect(to_camera(joints, ext))
            common = {
                "frame_dir": cam["name"],
                "label": int(labels["class_id"]),
                "img_shape": (h, w),
                "original_shape": (h, w),
                "total_frames": int(labels["frames"]),
                "frame_labels": frame_labels.astype(np.int64),  # class of every frame
            }
            ann2d.append(
                {
                    **common,
                    "keypoint": uv[None].astype(np.float32),
                    "keypoint_score": flag[None].astype(np.float32),
                }
            )
            ann3d.append({**common, "keypoint": kinect[None].astype(np.float32)})
            side = "val" if clip in val else "train"
            split[side].append(cam["name"])
            split[f"xsub_{side}"].append(cam["name"])
            if len(cams) > 1:
                held_out = cam["index"] == XVIEW_VAL_CAMERA
                split["xview_val" if held_out else "xview_train"].append(cam["name"])
    if not split["xview_train"]:
        del split["xview_train"], split["xview_val"]
    return {"split": split, "annotations": ann2d}, {"split": split, "annotations": ann3d}


def write(out_dir: Path, clips: list[str], val_fraction: float) -> list[Path]:
    a2, a3 = build(out_dir, clips, val_fraction)
    out = []
    for name, data in ((FILE_2D, a2), (FILE_3D, a3)):
        out.append(files.write_bytes(Path(out_dir) / name, pickle.dumps(data, protocol=4)))
    return out
