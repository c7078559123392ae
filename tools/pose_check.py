"""How well an off-the-shelf 2-D pose estimator sees the people of a rendered data set.

Runs MediaPipe Pose (``mediapipe==0.10.14``, its legacy ``solutions.pose``, whose models ship
inside the wheel) on every frame of every video of a data set made by
``python -m kinetic_gan_addon.batch render``, each frame on its own (``static_image_mode``),
and compares its keypoints with our 2-D labels (``joints2d_C….npy``, pixels of the video):

- detection rate: the share of frames in which it finds a person;
- keypoint distance: for the 12 joints both skeletons have (shoulders, elbows, wrists, hips,
  knees, ankles), the pixel distance between its keypoint and our joint divided by the body's
  height in the frame (the vertical extent of our 2-D joints); the median over every joint of
  every detected frame.

Both per camera and over the whole set. MediaPipe pins its own numpy and protobuf, so it runs
in its own environment, outside the project's two (``make pose-check``)::

    python3.11 -m venv .venv/mp && .venv/mp/bin/pip install mediapipe==0.10.14
    .venv/mp/bin/python -m tools.pose_check out/pose-check [--json report.json] [--misses DIR]

The JSON report also counts the frames found in each video (``videos``).
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

NTU_JOINTS = json.loads(
    (Path(__file__).resolve().parents[1] / "rigs" / "presets" / "ntu25.json").read_text("utf-8")
)["ntu_joints"]
# MediaPipe Pose landmark index for NTU joints both have (left and right: the person's own)
MEDIAPIPE = {
    "ShoulderLeft": 11,
    "ShoulderRight": 12,
    "ElbowLeft": 13,
    "ElbowRight": 14,
    "WristLeft": 15,
    "WristRight": 16,
    "HipLeft": 23,
    "HipRight": 24,
    "KneeLeft": 25,
    "KneeRight": 26,
    "AnkleLeft": 27,
    "AnkleRight": 28,
}


def frames_of(video: Path):
    """RGB frames (H, W, 3) uint8 of an MP4 or of a folder of PNG frames."""
    import cv2

    if video.is_dir():
        for png in sorted(video.glob("*.png")):
            yield cv2.cvtColor(cv2.imread(str(png)), cv2.COLOR_BGR2RGB)
        return
    cap = cv2.VideoCapture(str(video))
    try:
        while True:
            ok, bgr = cap.read()
            if not ok:
                return
            yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    finally:
        cap.release()


def check(dataset: Path, misses: Path | None = None) -> dict:
    """The report; with ``misses``, every frame without a person found is also written there as
    ``SAMPLE_tTTT.png``, to look at what the estimator could not see."""
    import cv2
    import mediapipe as mp

    ours = [NTU_JOINTS.index(n) for n in MEDIAPIPE]
    theirs = list(MEDIAPIPE.values())
    per_cam: dict[str, dict] = {}
    per_video: dict[str, dict] = {}
    if misses is not None:
        misses.mkdir(parents=True, exist_ok=True)
    with mp.solutions.pose.Pose(static_image_mode=True, model_complexity=1) as estimator:
        for clip in sorted(p for p in (dataset / "clips").iterdir() if p.is_dir()):
            for labels_file in sorted(clip.glob("joints2d_C[0-9][0-9][0-9].npy")):
                cam = labels_file.stem.split("_")[1]
                name = clip.name.split("P", 1)
                sample = f"{name[0]}{cam}P{name[1]}"
                video = clip / f"{sample}.mp4"
                if not video.exists():
                    video = clip / sample
                labels = np.load(labels_file).astype(np.float64)
                stats = per_cam.setdefault(cam, {"frames": 0, "detected": 0, "errors": []})
                counts = per_video.setdefault(sample, {"frames": 0, "detected": 0})
                for t, rgb in enumerate(frames_of(video)):
                    h, w = rgb.shape[:2]
                    stats["frames"] += 1
                    counts["frames"] += 1
                    result = estimator.process(rgb)
                    if result.pose_landmarks is None:
                        if misses is not None:
                            bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
                            cv2.imwrite(str(misses / f"{sample}_t{t:03d}.png"), bgr)
                        continue
                    stats["detected"] += 1
                    counts["detected"] += 1
                    lm = result.pose_landmarks.landmark
                    uv = np.array([[lm[i].x * w - 0.5, lm[i].y * h - 0.5] for i in theirs])
                    height = np.ptp(labels[t, :, 1])
                    err = np.linalg.norm(uv - labels[t, ours], axis=1) / max(height, 1.0)
                    stats["errors"].extend(err.tolist())
    report = {"dataset": str(dataset), "cameras": {}}
    all_frames = all_detected = 0
    all_errors: list[float] = []
    for cam, s in sorted(per_cam.items()):
        report["cameras"][cam] = _summary(s["frames"], s["detected"], s["errors"])
        all_frames += s["frames"]
        all_detected += s["detected"]
        all_errors += s["errors"]
    report["all"] = _summary(all_frames, all_detected, all_errors)
    report["videos"] = dict(sorted(per_video.items()))
    return report


def _summary(frames: int, detected: int, errors: list[float]) -> dict:
    return {
        "frames": frames,
        "detected": detected,
        "detection_rate": round(detected / frames, 4) if frames else 0.0,
        "median_error_of_height": round(float(np.median(errors)), 4) if errors else None,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", type=Path, help="a data set folder (with clips/)")
    parser.add_argument("--json", type=Path, help="also write the report here")
    parser.add_argument(
        "--misses", type=Path, help="write every frame without a person found here, as PNG"
    )
    args = parser.parse_args(argv)
    report = check(args.dataset, args.misses)
    for cam, s in [*report["cameras"].items(), ("all", report["all"])]:
        err = s["median_error_of_height"]
        print(
            f"{cam:>5}: {s['detected']:4d}/{s['frames']:4d} frames detected "
            f"({100 * s['detection_rate']:.1f} %), median keypoint distance "
            + ("-" if err is None else f"{100 * err:.1f} % of body height")
        )
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
