"""Batch rendering on Ray, on a real local Ray cluster (2 CPUs, loopback only): the same data set
as the local renderer, a worker killed mid-clip, a driver killed and run again. The spec is the
batch tests' minimal one (2 classes × 1 clip × 2 cameras × 8 frames at 64×48, Workbench) with a
small random-weight model."""

import importlib.util
import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

if importlib.util.find_spec("ray") is None:
    pytest.skip(
        "ray is not installed (the Blender 4.5 environment has it)", allow_module_level=True
    )
bpy = pytest.importorskip("bpy")

from batch_support import assert_same_files, random_model, spec_text, tree, wait_rows  # noqa: E402

from kinetic_gan_addon.batch.blender import ray_tasks  # noqa: E402
from kinetic_gan_addon.batch.core import files, ray_engine  # noqa: E402
from kinetic_gan_addon.batch.core.spec import SpecError  # noqa: E402
from kinetic_gan_addon.compat import render as compat_render  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A Ray head on this machine (2 CPUs, every server on 127.0.0.1), shut down afterwards;
    the test process is connected to it as a driver."""
    root = tmp_path_factory.mktemp("ray")
    spec = root / "spec.toml"
    spec.write_text(spec_text(random_model(root / "tiny.safetensors")), encoding="utf-8")
    with pytest.MonkeyPatch.context() as mp:
        # Read by Ray when first imported; inherited by the Ray processes and the drivers below.
        for key, value in ray_engine.PRIVATE_CLUSTER_ENV.items():
            mp.setenv(key, value)
        mp.setenv(compat_render.GL_ENV, "1" if compat_render.gl_available() else "0")
        import ray

        info = ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
        try:
            assert {n["NodeManagerAddress"] for n in ray.nodes()} == {"127.0.0.1"}
            yield {"root": root, "spec": spec, "address": info.address_info["gcs_address"]}
        finally:
            ray.shutdown()


def _cli(cluster, module, out, *extra):
    return [sys.executable, "-m", module, "render", str(cluster["spec"]), "--out", str(out), *extra]


def _run(cmd):
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


@pytest.fixture(scope="module")
def reference(cluster):
    """The data set of the local renderer."""
    out = cluster["root"] / "local"
    _run(_cli(cluster, "kinetic_gan_addon.batch", out))
    return out


def _partials(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if p.name.endswith(files.PARTIAL)]


def _rows(out: Path) -> list[str]:
    return [json.loads(x)["clip"] for x in (out / "manifest.jsonl").read_text().splitlines()]


def _same_data_set(out: Path, ref: Path) -> None:
    assert_same_files(tree(out), tree(ref))  # labels, manifest, videos
    assert _partials(out) == []


def test_ray_renders_the_local_data_set(cluster, reference, tmp_path):
    log = io.StringIO()
    summary = ray_engine.render(
        cluster["spec"], tmp_path / "out", workers=2, stream=log, tasks=ray_tasks
    )
    assert summary["complete"] and summary["clips_rendered"] == 2 and summary["clips_skipped"] == 0
    assert summary["engine"] == "BLENDER_WORKBENCH" and summary["retried_attempts"] == 0
    assert sum(w["clips"] for w in summary["workers"]) == 2
    assert all(w["clips_per_hour"] > 0 for w in summary["workers"])
    assert "data set complete" in log.getvalue() and "clips/h" in log.getvalue()
    _same_data_set(tmp_path / "out", reference)


def _kill_first_worker(out: Path, killed: list, stop: threading.Event):
    """Wait for a clip's staging folder ``.<clip>.<pid>.partial`` and SIGKILL its Ray worker."""
    clips = out / "clips"
    while not stop.is_set():
        for p in clips.glob(f".*{files.PARTIAL}") if clips.is_dir() else []:
            pid = int(p.name[: -len(files.PARTIAL)].rsplit(".", 1)[1])
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
            if cmdline.startswith(b"ray::"):  # a worker of the test cluster
                os.kill(pid, signal.SIGKILL)
            killed.append((p.name, cmdline))
            return
        time.sleep(0.005)


def test_killed_worker_is_retried(cluster, reference, tmp_path):
    out = tmp_path / "out"
    killed, stop = [], threading.Event()
    watcher = threading.Thread(target=_kill_first_worker, args=(out, killed, stop))
    watcher.start()
    try:
        summary = ray_engine.render(
            cluster["spec"], out, workers=2, stream=io.StringIO(), tasks=ray_tasks
        )
    finally:
        stop.set()
        watcher.join()
    assert len(killed) == 1, "no worker was killed mid-clip"
    assert killed[0][1].startswith(b"ray::"), killed  # the folder was a Ray worker's
    assert summary["complete"] and summary["clips_rendered"] == 2
    assert summary["retried_attempts"] == 1  # the dead attempt's staging folder was removed
    assert _rows(out) == ["S001P001R001A001", "S001P001R001A002"]  # one row per clip
    _same_data_set(out, reference)


def test_killed_driver_resumes_with_the_remaining_clips(cluster, reference, tmp_path):
    out = tmp_path / "out"
    cmd = _cli(cluster, "kinetic_gan_addon.batch", out, "--engine", "ray")
    cmd += ["--address", cluster["address"]]
    first = subprocess.Popen(
        [*cmd, "--workers", "1"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    wait_rows(out, 1, first)
    while not _partials(out):  # the second clip is being rendered
        assert first.poll() is None, first.communicate()[1][-3000:]
        time.sleep(0.002)
    first.send_signal(signal.SIGKILL)
    first.communicate()
    assert _rows(out) == ["S001P001R001A001"]  # one clip at a time: the second was in flight
    # Its staging folder is deleted by the dying worker or, if that was killed first, by the
    # next run; either way the finished data set below has none.
    second = _run(cmd)
    assert "1 clip(s) already finished, skipped" in second.stderr
    assert "1 clip(s) rendered" in second.stderr and "data set complete" in second.stderr
    _same_data_set(out, reference)


def test_bad_character_is_reported_before_anything_is_written(cluster, tmp_path):
    """The armature is looked up by the workers' scene set-up, before ``--out`` is created."""
    blend = tmp_path / "empty.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    spec = tmp_path / "spec.toml"
    spec.write_text(
        cluster["spec"].read_text()
        + f'\n[character]\nblend = "{blend}"\narmature = "NoSuchRig"\npreset = "auto"\n'
    )
    out = tmp_path / "out"
    with pytest.raises(SpecError, match="character.armature.*NoSuchRig"):
        ray_engine.render(spec, out, workers=2, stream=io.StringIO(), tasks=ray_tasks)
    assert not out.exists()


def test_bench_compares_local_and_ray(cluster):
    from kinetic_gan_addon.batch import ray_bench
    from kinetic_gan_addon.batch.blender import worker

    text = io.StringIO()
    try:
        report = ray_bench.run(cluster["spec"], workers=(1, 2), stream=text)
    finally:  # the local run built its scene in this process
        worker._WORKERS.clear()
        bpy.ops.wm.read_factory_settings(use_empty=True)
    assert set(report["runs"]) == {"local", "ray1", "ray2"}
    assert all(r["clips"] == 2 and r["clips_per_hour"] > 0 for r in report["runs"].values())
    assert report["same_manifest"] and 0 <= report["task_overhead_s"] < 5.0
    for line in ("ray2 / ray1", "ray1 / local", "per-task overhead", "same manifest"):
        assert line in text.getvalue()


def test_sigterm_on_a_private_instance_stops_and_resumes(cluster, reference, tmp_path):
    """Without --address the command starts its own Ray instance (loopback) and stops it."""
    out = tmp_path / "out"
    cmd = _cli(cluster, "kinetic_gan_addon.batch.ray_cli", out, "--workers", "1")  # same code
    first = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    wait_rows(out, 1, first)
    first.send_signal(signal.SIGTERM)
    _, err = first.communicate(timeout=120)
    assert first.returncode in (0, 130), err[-3000:]
    assert _partials(out) == []
    if first.returncode == 130:  # the signal came before the last clip was submitted
        assert b"stopped by SIGTERM" in err and not (out / "pyskl_2d.pkl").exists()
    second = _run(cmd)
    assert "already finished, skipped" in second.stderr
    _same_data_set(out, reference)
