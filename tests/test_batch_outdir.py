"""The batch renderer's --out folder: a folder that is not a data set of this renderer is refused
untouched, and in its own data sets the renderer deletes only temporary files it named, at the
levels it owns, and never a file it does not name inside a clip folder."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from batch_support import assert_same_files, random_model, spec_text, tree

from kinetic_gan_addon.batch.core import driver, files, manifest

REPO = Path(__file__).resolve().parents[1]


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _everything(root: Path) -> dict[str, bytes | None]:
    """Every entry under ``root`` (folders as None), hidden ones included."""
    return {
        p.relative_to(root).as_posix(): (None if p.is_dir() else p.read_bytes())
        for p in sorted(root.rglob("*"))
    }


def _unrelated_tree(root: Path, pid: int = 999999) -> None:
    """A user's folder that happens to use names the renderer writes."""
    (root / "clips" / "S001P001R001A008").mkdir(parents=True)
    (root / "clips" / "S001P001R001A008" / "important.txt").write_text("thesis notes")
    (root / "manifest.jsonl").write_text('{"clip": "mine"}\n')
    (root / "contact_sheet.png").write_bytes(b"\x89PNG not ours")
    (root / "pyskl_2d.pkl").write_bytes(b"pickled by someone else")
    (root / "photos").mkdir()
    (root / "photos" / f".thesis.{pid}.partial").write_text("draft")
    album = root / "photos" / f".album.{pid - 1}.partial"
    album.mkdir()
    (album / "a.jpg").write_bytes(b"\xff\xd8 jpeg")
    (root / f".manifest.jsonl.{pid}.partial").write_text("also not ours")


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    root = tmp_path_factory.mktemp("outdir")
    model = random_model(root / "tiny.safetensors")
    spec = root / "spec.toml"
    spec.write_text(spec_text(model, backend="numpy"), encoding="utf-8")
    return driver.prepare(spec)


def test_unrelated_folder_is_refused_untouched(prepared, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    _unrelated_tree(out)
    before = _everything(out)
    with pytest.raises(driver.OutDirError, match=r"not empty.*not a data set"):
        driver.open_out_dir(out, prepared, sys.stderr)
    assert _everything(out) == before


def test_out_that_is_a_file_is_refused(prepared, tmp_path):
    out = tmp_path / "a_file"
    out.write_bytes(b"data")
    with pytest.raises(driver.OutDirError, match="not a folder"):
        driver.open_out_dir(out, prepared, sys.stderr)
    assert out.read_bytes() == b"data"


def test_new_and_empty_folders_get_the_marker(prepared, tmp_path):
    for out in (tmp_path / "new" / "deeper", tmp_path / "empty"):
        if out.name == "empty":
            out.mkdir()
        todo, done, _ = driver.open_out_dir(out, prepared, sys.stderr)
        assert (out / driver.MARKER).is_file() and (out / driver.SPEC_RECORD).is_file()
        assert len(todo) == len(prepared.plan) and done == 0


def test_a_shard_claiming_the_same_new_folder_is_not_foreign(prepared, tmp_path):
    """Two shards start on one new folder: the first has written its marker under a temporary
    name and not renamed it yet when the second looks."""
    out = tmp_path / "shared"
    out.mkdir()
    (out / f".{driver.MARKER}.{os.getpid() + 1}.partial").write_text(driver.MARKER_TEXT)
    driver.open_out_dir(out, prepared, sys.stderr)
    assert (out / driver.MARKER).is_file()
    (out / "holiday.jpg").write_bytes(b"\xff\xd8")  # a foreign file still makes it foreign
    other = tmp_path / "other"
    other.mkdir()
    (other / f".{driver.MARKER}.{os.getpid() + 1}.partial").write_text(driver.MARKER_TEXT)
    (other / "holiday.jpg").write_bytes(b"\xff\xd8")
    with pytest.raises(driver.OutDirError, match="not empty"):
        driver.open_out_dir(other, prepared, sys.stderr)


def test_folder_made_before_the_marker_is_still_resumed(prepared, tmp_path):
    out = tmp_path / "old"
    driver.open_out_dir(out, prepared, sys.stderr)
    (out / driver.MARKER).unlink()
    driver.open_out_dir(out, prepared, sys.stderr)  # spec.json is a record of ours
    assert (out / driver.MARKER).is_file()


def test_own_data_set_loses_only_its_own_stale_files(prepared, tmp_path):
    out = tmp_path / "set"
    driver.open_out_dir(out, prepared, sys.stderr)
    dead = _dead_pid()
    ours = [
        out / f".manifest.jsonl.{dead}.partial",
        out / f".pyskl_2d.pkl.{dead}.partial",
        out / "clips" / f".S001P001R001A001.{dead}.partial",
    ]
    (out / "clips").mkdir()
    ours[0].write_text("torn")
    ours[1].write_text("torn")
    ours[2].mkdir()
    (ours[2] / "labels.json").write_text("{")
    (out / "notes").mkdir()
    (out / "notes" / f".manifest.jsonl.{dead}.partial").write_text("a user's file")
    (out / f".thesis.{dead}.partial").write_text("a user's file")
    (out / "clips" / f".holiday.{dead}.partial").mkdir()
    (out / "clips" / "S001P001R001A001").mkdir()
    (out / "clips" / "S001P001R001A001" / f".labels.json.{dead}.partial").write_text("user")
    before = {k: v for k, v in _everything(out).items() if not any(k.startswith(
        p.relative_to(out).as_posix()) for p in ours)}  # fmt: skip
    driver.open_out_dir(out, prepared, sys.stderr)
    assert not any(p.exists() for p in ours)
    assert _everything(out) == before


def test_reuse_with_a_new_spec_until_a_clip_is_finished(prepared, tmp_path):
    out = tmp_path / "set"
    driver.open_out_dir(out, prepared, sys.stderr)
    record = out / driver.SPEC_RECORD
    record.write_text("not json {", encoding="utf-8")  # damaged, no clip finished: rewritten
    driver.open_out_dir(out, prepared, sys.stderr)
    assert json.loads(record.read_text())["motion"]["seed"] == 7
    old = json.loads(record.read_text())
    other = {**old, "motion": {**old["motion"], "psi": [9.0, 9.0]}}
    record.write_text(json.dumps(other), encoding="utf-8")
    driver.open_out_dir(out, prepared, sys.stderr)  # another spec, no clip finished: taken over
    assert json.loads(record.read_text()) == old
    manifest.append(out, {"clip": "S001P001R001A001", "files": []})
    record.write_text(json.dumps(other), encoding="utf-8")
    with pytest.raises(driver.OutDirError, match=r"different spec \(differs in: motion\.psi\)"):
        driver.open_out_dir(out, prepared, sys.stderr)
    record.write_bytes(b"\xff\xfe not json")
    with pytest.raises(driver.OutDirError, match="not JSON"):
        driver.open_out_dir(out, prepared, sys.stderr)


def test_commit_keeps_files_it_does_not_name(tmp_path):
    pytest.importorskip("bpy")
    from kinetic_gan_addon.batch.blender import worker

    out = tmp_path / "set"
    final = out / "clips" / "S001P001R001A001"
    final.mkdir(parents=True)
    (final / "important.txt").write_text("keep me")
    (final / "labels.json").write_text("old attempt")
    (final / "preview.png").write_text("old attempt, not made again")
    (final / "S001C001P001R001A001").mkdir()
    (final / "S001C001P001R001A001" / "000001.png").write_text("old frame")
    (final / "S001C001P001R001A001" / "mine.png").write_text("a user's picture")
    stage = out / "clips" / f".S001P001R001A001.{os.getpid()}.partial"
    stage.mkdir()
    (stage / "labels.json").write_text("new")
    (stage / "joints3d.npy").write_text("new")
    entries = worker._commit(stage, final, out, ["labels.json", "joints3d.npy"])
    assert [e["path"] for e in entries] == [
        "clips/S001P001R001A001/joints3d.npy",
        "clips/S001P001R001A001/labels.json",
    ]
    assert sorted(_everything(final)) == [
        "S001C001P001R001A001",
        "S001C001P001R001A001/mine.png",
        "important.txt",
        "joints3d.npy",
        "labels.json",
    ]
    assert (final / "important.txt").read_text() == "keep me"
    assert (final / "labels.json").read_text() == "new"


@pytest.mark.bpy
@pytest.mark.slow
def test_render_never_touches_unrelated_files(tmp_path):
    """End to end: a user's folder is refused with exit 2 and left as it was; in a finished data
    set, files the user added (also inside a clip folder) survive a resume that redoes a clip."""
    pytest.importorskip("bpy")
    from kinetic_gan_addon.compat import render as compat_render

    model = random_model(tmp_path / "tiny.safetensors")
    spec = tmp_path / "spec.toml"
    spec.write_text(spec_text(model, backend="numpy"), encoding="utf-8")
    env = dict(os.environ)
    env[compat_render.GL_ENV] = "1" if compat_render.gl_available() else "0"

    def run(out):
        return subprocess.run(
            [sys.executable, "-m", "kinetic_gan_addon.batch", "render", str(spec), "--out", out],
            capture_output=True, text=True, cwd=REPO, env=env, timeout=300,
        )  # fmt: skip

    mine = tmp_path / "mine"
    mine.mkdir()
    _unrelated_tree(mine)
    before = _everything(mine)
    proc = run(mine)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert "is not a data set of this renderer" in proc.stderr and "Traceback" not in proc.stderr
    assert _everything(mine) == before

    out = tmp_path / "set"
    assert run(out).returncode == 0
    reference = tree(out)
    clip = out / "clips" / "S001P001R001A001"
    (clip / "important.txt").write_text("added by the user")
    (out / "photos").mkdir()
    (out / "photos" / f".thesis.{_dead_pid()}.partial").write_text("draft")
    (clip / "labels.json").write_text("damaged")  # the clip is redone
    proc = run(out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "1 clip(s) rendered" in proc.stderr
    after = tree(out)
    assert after.pop("clips/S001P001R001A001/important.txt") == b"added by the user"
    assert after.pop(next(k for k in after if k.startswith("photos/"))) == b"draft"
    assert_same_files(after, reference)


def test_temporary_names_are_recognised_exactly():
    assert files.temp_target(".a.b.12.partial") == ("a.b", 12)
    assert files.temp_target(files.temp_path(Path("x/manifest.jsonl")).name) == (
        "manifest.jsonl", os.getpid()
    )  # fmt: skip
    for name in ("a.12.partial", ".a.x12.partial", ".a.12.partial.bak", ".12.partial"):
        assert files.temp_target(name) is None


def _claim_in_step(prepared, root: Path, count: int, barrier, seed: int) -> None:
    import random
    import time

    rng = random.Random(seed)
    refused = []
    with open(os.devnull, "w") as devnull:
        for i in range(count):
            barrier.wait()
            time.sleep(rng.uniform(0.0, 0.0015))  # the two shards a little out of step
            try:
                driver.open_out_dir(root / "sets" / f"set{i}", prepared, devnull)
            except driver.OutDirError as exc:
                refused.append(str(exc))
    (root / f"refused{seed}.json").write_text(json.dumps(refused))


def test_shards_claiming_new_folders_at_the_same_instant_never_refuse(prepared, tmp_path):
    """Two shards open the same new folder at once, over and over: the one that lists the folder
    while the other's marker and spec record appear must still take it as its own data set."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    count, barrier = 1500, ctx.Barrier(2)
    procs = [
        ctx.Process(target=_claim_in_step, args=(prepared, tmp_path, count, barrier, seed))
        for seed in range(2)
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0, 0]
    refused = [e for s in range(2) for e in json.loads((tmp_path / f"refused{s}.json").read_text())]
    assert refused == [], (len(refused), refused[0])
    assert all((tmp_path / "sets" / f"set{i}" / driver.MARKER).is_file() for i in range(count))
