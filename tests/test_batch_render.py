"""Batch renderer end to end with bpy: videos, labels vs Blender's projection, kill + resume,
SIGTERM, shards, dry run. The spec is examples/minimal.toml's size (2 classes × 1 clip × 2 cameras ×
8 frames at 64×48, Workbench) with a small random-weight model; runs that must survive signals
are separate processes."""

import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from batch_support import (  # noqa: E402
    assert_same_files,
    random_model,
    spec_text,
    tree,
    wait_rows,
)

from kinetic_gan_addon.batch.core import mp4, pose  # noqa: E402
from kinetic_gan_addon.batch.core.plan import build_plan  # noqa: E402
from kinetic_gan_addon.batch.core.spec import parse_spec  # noqa: E402
from kinetic_gan_addon.compat import render as compat_render  # noqa: E402
from kinetic_gan_addon.deps import model_runtime, rigs, submodule  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.slow]
if not hasattr(model_runtime, "load_generator"):
    pytest.skip("model_runtime.load_generator is not available yet", allow_module_level=True)
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("batch")
    model = random_model(root / "tiny.safetensors")
    spec = root / "spec.toml"
    spec.write_text(spec_text(model, backend="numpy"), encoding="utf-8")
    env = dict(os.environ)
    env[compat_render.GL_ENV] = "1" if compat_render.gl_available() else "0"
    return {"root": root, "spec": spec, "env": env}


def _cmd(setup, out, *extra):
    return [
        sys.executable,
        "-m",
        "kinetic_gan_addon.batch",
        "render",
        str(setup["spec"]),
        "--out",
        str(out),
        *extra,
    ]


def _batch(env, *args):
    """``python -m kinetic_gan_addon.batch ARGS`` from the repository, output captured."""
    return subprocess.run(
        [sys.executable, "-m", "kinetic_gan_addon.batch", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        timeout=300,
    )


def _run(setup, out, *extra, check=True):
    proc = _batch(setup["env"], "render", setup["spec"], "--out", out, *extra)
    if check:
        assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def _no_partials(out: Path):
    left = [p for p in out.rglob("*") if p.name.endswith(".partial")]
    assert left == []


@pytest.fixture(scope="module")
def reference(setup):
    out = setup["root"] / "reference"
    proc = _run(setup, out)
    return out, proc


def test_full_run_outputs(reference):
    out, proc = reference
    assert "data set complete" in proc.stderr and "frames/s" in proc.stderr
    rows = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    assert [r["clip"] for r in rows] == ["S001P001R001A001", "S001P001R001A002"]
    assert [r["class_name"] for r in rows] == ["walk", "jump"]
    for row in rows:
        clip = out / "clips" / row["clip"]
        labels = json.loads((clip / "labels.json").read_text())
        assert labels["class_id"] == row["class_id"] and labels["seed"] == 7
        assert labels["frames"] == 8 and labels["resolution"] == [64, 48] and labels["fps"] == 30.0
        assert labels["model"]["hash"] and labels["character"]["kind"] == "body"
        assert labels["model"]["backend"] == "numpy"
        j3 = np.load(clip / "joints3d.npy")
        reach = np.linalg.norm(j3 - j3[:, :1], axis=-1).max()
        assert labels["plausibility"]["max_reach_m"] == pytest.approx(reach, abs=1e-4)
        pelvis = (j3[:, 0, 2] - j3[..., 2].min(axis=1)).min()
        assert labels["plausibility"]["min_pelvis_m"] == pytest.approx(pelvis, abs=1e-4)
        assert labels["plausibility"]["implausible"] == (reach > 1.5 or pelvis < 0.2)
        k = labels["plausibility"]["redraws"]  # the spec's default: implausible = "redraw"
        assert labels["plausibility"]["motion_seed"] == 7 + k * 1_000_000_007
        assert len(labels["cameras"]) == 2
        assert np.load(clip / "joints3d.npy").shape == (8, 25, 3)
        for cam in labels["cameras"]:
            assert len(cam["extrinsics"]) == 8 and np.array(cam["K"]).shape == (3, 3)
            c = f"C{cam['index']:03d}"
            assert np.load(clip / f"joints2d_{c}.npy").shape == (8, 25, 2)
            assert np.load(clip / f"joints2d_{c}_inframe.npy").dtype == bool
            video = clip / f"{cam['name']}.mp4"
            info = mp4.video_info(video)
            assert (info.frames, info.width, info.height, info.codec) == (8, 64, 48, "avc1")
            movie = bpy.data.movieclips.load(str(video))  # Blender's own reading of the file
            try:
                assert movie.frame_duration == 8 and tuple(movie.size) == (64, 48)
            finally:
                bpy.data.movieclips.remove(movie)
            ntu = submodule("model_runtime.data.ntu_skeleton")
            frames = ntu.read_skeleton(clip / f"{cam['name']}.skeleton")
            assert len(frames) == 8 and len(frames[0]) == 1
            # NTU's pixel columns index the Kinect's mirrored image: the render's, flipped
            body = np.stack([f[0].joints for f in frames])
            uv = np.load(clip / f"joints2d_{c}.npy")
            np.testing.assert_allclose(63 - body[..., 5], uv[..., 0], atol=1e-3)
            np.testing.assert_allclose(body[..., 6], uv[..., 1], atol=1e-3)
            proj = ntu.camera_to_pixels(body[..., :3], np.array(cam["K"]))
            np.testing.assert_allclose(body[..., 5:7], proj, atol=1e-6)
        files_listed = {e["path"] for e in row["files"]}
        assert all((out / p).is_file() for p in files_listed)
    ann = pickle.loads((out / "pyskl_2d.pkl").read_bytes())
    assert len(ann["annotations"]) == 4
    a0 = ann["annotations"][0]
    assert a0["keypoint"].shape == (1, 8, 25, 2) and a0["keypoint_score"].shape == (1, 8, 25)
    assert a0["img_shape"] == (48, 64) and a0["total_frames"] == 8
    assert sorted(ann["split"]["train"] + ann["split"]["val"]) == sorted(
        a["frame_dir"] for a in ann["annotations"]
    )
    assert (out / "contact_sheet.png").read_bytes().startswith(b"\x89PNG")
    _no_partials(out)


def test_dry_run_writes_nothing(setup):
    out = setup["root"] / "dry"
    proc = _run(setup, out, "--dry-run")
    assert "S001P001R001A002" in proc.stdout and "32 to render" in proc.stdout
    assert not out.exists()


def test_unknown_class_writes_nothing(setup, tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text(setup["spec"].read_text().replace('"jump"', '"jmup"'))
    out = tmp_path / "out"
    proc = _batch(setup["env"], "render", spec, "--out", out)
    assert proc.returncode == 2 and "motion.classes" in proc.stderr and "'jmup'" in proc.stderr
    assert not out.exists()


def _wait_staging(out: Path, proc, timeout=120.0):
    """Until a clip's staging folder exists (the first clip is being rendered)."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        clips = out / "clips"
        if clips.is_dir() and any(p.name.endswith(".partial") for p in clips.iterdir()):
            return
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        time.sleep(0.005)
    raise AssertionError("no clip started in time")


def _popen(setup, out):
    return subprocess.Popen(
        _cmd(setup, out), cwd=REPO, env=setup["env"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )


def test_sigkill_then_resume_gives_the_same_data_set(setup, reference):
    ref_out, _ = reference
    out = setup["root"] / "killed"
    # 1. killed while the first clip renders: nothing is finished
    proc = _popen(setup, out)
    _wait_staging(out, proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert not (out / "manifest.jsonl").exists() or not (out / "manifest.jsonl").read_text()
    # 2. the resumed run is killed just after its first clip: one row, the second clip lost
    proc = _popen(setup, out)
    wait_rows(out, 1, proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    rows = (out / "manifest.jsonl").read_text().splitlines()
    assert len(rows) == 1
    # 3. the next run finishes only the second clip and cleans up after the killed runs
    third = _run(setup, out)
    assert "1 clip(s) already finished, skipped" in third.stderr
    assert "1 clip(s) rendered" in third.stderr
    assert_same_files(tree(out), tree(ref_out))  # labels, manifest, videos
    _no_partials(out)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_stops_after_the_clip_and_resumes(setup, reference, sig):
    ref_out, _ = reference
    out = setup["root"] / f"stopped_{sig.name}"
    proc = subprocess.Popen(
        _cmd(setup, out), cwd=REPO, env=setup["env"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    wait_rows(out, 1, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    # the signal came while the second (last) clip was rendering: it is finished, then the run
    # stops without writing the data-set files
    assert proc.returncode == 130, err[-2000:]
    _no_partials(out)
    assert sig.name.encode() in err and b"resume" in err
    assert not (out / "pyskl_2d.pkl").exists()
    _run(setup, out)
    assert_same_files(tree(out), tree(ref_out))


def test_shards_add_up_to_the_unsharded_data_set(setup, reference):
    ref_out, _ = reference
    out = setup["root"] / "sharded"
    first = _run(setup, out, "--shard", "1/2")
    assert "1 clip(s) rendered" in first.stderr and "this shard is done" in first.stderr
    assert [json.loads(x)["clip"] for x in (out / "manifest.jsonl").read_text().splitlines()] == [
        "S001P001R001A001"
    ]
    second = _run(setup, out, "--shard", "2/2")
    assert "data set complete" in second.stderr
    assert_same_files(tree(out), tree(ref_out))


def test_damaged_clip_is_rendered_again(setup, reference):
    """Resume checks the files, not only the manifest: a truncated video is redone."""
    ref_out, _ = reference
    out = setup["root"] / "damaged"
    shutil.copytree(ref_out, out)
    video = out / "clips" / "S001P001R001A002" / "S001C002P001R001A002.mp4"
    video.write_bytes(video.read_bytes()[:-100])
    proc = _run(setup, out)
    assert "1 clip(s) already finished, skipped" in proc.stderr
    assert "1 clip(s) rendered" in proc.stderr
    assert_same_files(tree(out), tree(ref_out))


def test_concurrent_shards_into_one_folder(setup, reference):
    ref_out, _ = reference
    out = setup["root"] / "concurrent"
    procs = [
        subprocess.Popen(
            _cmd(setup, out, "--shard", f"{i}/2"),
            cwd=REPO,
            env=setup["env"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        for i in (1, 2)
    ]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    assert_same_files(tree(out), tree(ref_out))


def test_2d_joints_match_world_to_camera_view(setup, tmp_path):
    """In this process: render two clips, then check the second one's labels against the
    evaluated scene (the mannequin's keys are overwritten from clip to clip)."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    from kinetic_gan_addon.batch.blender import worker
    from kinetic_gan_addon.batch.core.spec import check_classes

    spec = parse_spec(setup["spec"])
    g = model_runtime.load_generator(spec.model.path)
    items = build_plan(spec, list(g.classes), check_classes(spec, list(g.classes)))
    try:
        worker.render_clip(items[0], tmp_path, spec)
        worker.render_clip(items[1], tmp_path, spec)
        stage = worker.worker_for(spec).stage
        clip = tmp_path / "clips" / items[1].name
        joints = np.load(clip / "joints3d.npy").astype(np.float64)
        labels = json.loads((clip / "labels.json").read_text())
        sc = stage.scene
        arm = stage.character
        w, h = spec.render.resolution
        J = rigs.J
        checked = 0
        for c, cam_label in enumerate(labels["cameras"]):
            uv = np.load(clip / f"joints2d_C{cam_label['index']:03d}.npy")
            stage.aim(c, np.array(cam_label["extrinsics"][0]), cam_label["focal_length_mm"])
            cam = stage.cameras[c]
            for t in range(spec.motion.frames):
                sc.frame_set(t + 1)
                # the mannequin's evaluated bones sit on the labelled joints
                for pb in arm.pose.bones:
                    a = pose.SEGMENTS[pb.name][0]
                    head = np.array(arm.matrix_world @ pb.head)
                    np.testing.assert_allclose(head, joints[t, J[a]], atol=2e-3)
                for v in range(25):
                    p = world_to_camera_view(sc, cam, Vector(joints[t, v].tolist()))
                    if p.z <= 0:
                        continue
                    expect = (p.x * w - 0.5, (1.0 - p.y) * h - 0.5)
                    assert abs(uv[t, v, 0] - expect[0]) < 0.5 and abs(uv[t, v, 1] - expect[1]) < 0.5
                    checked += 1
        assert checked > 100
    finally:
        worker._WORKERS.clear()
        bpy.ops.wm.read_factory_settings(use_empty=True)


def test_user_character_from_a_blend_file(setup, tmp_path):
    """A rig in a .blend, retargeted with a preset: videos plus the rig's joint positions."""
    from kinetic_gan_addon import scene

    bpy.ops.wm.read_factory_settings(use_empty=True)
    rig = scene.add_reference_rig(bpy.context.scene, location=(0.3, 0.0, 0.0), name="Hero")
    blend = tmp_path / "hero.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    bones = len(rig.data.bones)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    text = setup["spec"].read_text()
    text = text.replace('classes = ["walk", "jump"]', 'classes = ["walk"]')
    spec = tmp_path / "user.toml"
    spec.write_text(
        text + '\n[character]\nblend = "hero.blend"\narmature = "Hero"\npreset = "ntu25"\n'
    )
    out = tmp_path / "out"
    proc = _batch(setup["env"], "render", spec, "--out", out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    clip = out / "clips" / "S001P001R001A001"
    labels = json.loads((clip / "labels.json").read_text())
    assert labels["character"]["kind"] == "blend" and labels["character"]["preset"] == "ntu25"
    rig_joints = np.load(clip / "rig_joints3d.npy")
    assert rig_joints.shape == (8, bones, 3) and np.isfinite(rig_joints).all()
    assert np.load(clip / "rig_joints2d_C002.npy").shape == (8, bones, 2)
    assert mp4.video_info(clip / "S001C001P001R001A001.mp4").frames == 8
    # a wrong armature name is an error naming it, and nothing is written
    bad = tmp_path / "bad.toml"
    bad.write_text(spec.read_text().replace('armature = "Hero"', 'armature = "Villain"'))
    out_bad = tmp_path / "out_bad"
    proc = _batch(setup["env"], "render", bad, "--out", out_bad)
    assert proc.returncode == 2 and "character.armature" in proc.stderr and "Villain" in proc.stderr
    assert not out_bad.exists()


def test_auto_mapping_a_prop_is_refused_before_anything_is_written(setup, tmp_path):
    """``preset = "auto"`` on an armature that is no humanoid (one chain of bones): exit 2 with
    a message naming the armature and the way out, and no output folder."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj = bpy.data.objects.new("Crane", bpy.data.armatures.new("Crane"))
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    parent = None
    for i in range(4):  # a vertical chain: no legs, no arms
        eb = obj.data.edit_bones.new(f"Bone.{i:03d}")
        eb.head, eb.tail, eb.parent = (0, 0, 0.5 * i), (0, 0, 0.5 * i + 0.5), parent
        parent = eb
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "crane.blend"), copy=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    spec = tmp_path / "crane.toml"
    spec.write_text(
        setup["spec"].read_text()
        + '\n[character]\nblend = "crane.blend"\narmature = "Crane"\npreset = "auto"\n'
    )
    out = tmp_path / "out"
    proc = _batch(setup["env"], "render", spec, "--out", out)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert "character.armature 'Crane'" in proc.stderr and "give character.preset" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_png_sequence_with_cycles_when_gl_is_missing(setup, tmp_path):
    """No OpenGL: Workbench falls back to Cycles with a warning; PNG frames instead of MP4."""
    text = setup["spec"].read_text().replace('classes = ["walk", "jump"]', 'classes = ["jump"]')
    text = text.replace("frames = 8", "frames = 4").replace("[[cameras]]\nazimuth = 45\n", "")
    text = text.replace('engine = "BLENDER_WORKBENCH"', 'engine = "BLENDER_WORKBENCH"\nsamples = 1')
    spec = tmp_path / "png.toml"
    spec.write_text(text + '\n[outputs]\nvideo = "png"\nskeleton = false\n')
    env = dict(setup["env"], **{compat_render.GL_ENV: "0"})
    out = tmp_path / "out"
    proc = _batch(env, "render", spec, "--out", out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "OpenGL is not available" in proc.stderr and "CYCLES" in proc.stderr
    clip = out / "clips" / "S001P001R001A002"
    labels = json.loads((clip / "labels.json").read_text())
    assert labels["engine"] == "CYCLES" and labels["engine_requested"] == "BLENDER_WORKBENCH"
    frames = sorted((clip / "S001C001P001R001A002").glob("*.png"))
    assert len(frames) == 4 and not list(clip.glob("*.skeleton"))
    img = bpy.data.images.load(str(frames[0]))
    try:
        assert tuple(img.size) == (64, 48)
    finally:
        bpy.data.images.remove(img)
    row = json.loads((out / "manifest.jsonl").read_text())
    assert sum(e["path"].endswith(".png") for e in row["files"]) == 5  # 4 frames + preview


def test_blender_entry_script_dry_run(setup):
    script = REPO / "kinetic_gan_addon" / "batch" / "blender_entry.py"
    out = setup["root"] / "entry"
    proc = subprocess.run(
        [sys.executable, str(script), "--", str(setup["spec"]), "--out", str(out), "--dry-run"],
        capture_output=True,
        text=True,
        env=setup["env"],
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "S001P001R001A002" in proc.stdout and not out.exists()


def test_bench_command(setup):
    proc = _batch(setup["env"], "bench", "--spec", setup["spec"], "--clips", "1")
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["clips"] == 1 and result["frames"] == 16
    assert result["bare_engine_s"] > 0 and result["pipeline_s"] > result["engine_inside_pipeline_s"]
    assert "clips/hour" in proc.stdout


def test_bench_renders_the_spec_with_another_engine(setup):
    proc = _batch(setup["env"], "bench", "--spec", setup["spec"], "--clips", "1",
                  "--render-engine", "CYCLES", "--samples", "2")  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["engine"] == "CYCLES" and result["samples"] == 2 and result["frames"] == 16
    bad = _batch(setup["env"], "bench", "--spec", setup["spec"], "--render-engine", "EEVEE")
    assert bad.returncode != 0 and "--render-engine" in bad.stderr and "CYCLES" in bad.stderr
