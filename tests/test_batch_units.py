"""Batch renderer: the bpy-free parts (spec, plan, shards, cameras, posing, manifest, files)."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from batch_support import MINIMAL

from kinetic_gan_addon.batch.core import cameras, files, manifest, mp4, plan, png, pose, pyskl
from kinetic_gan_addon.batch.core.spec import SpecError, check_classes, parse_spec
from kinetic_gan_addon.deps import rigs

REPO = Path(__file__).resolve().parents[1]


def write_spec(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def test_minimal_spec_defaults(tmp_path):
    spec = parse_spec(write_spec(tmp_path, MINIMAL))
    m = spec.motion
    assert m.classes == ("walk", "jump")
    assert m.frames == 8 and m.seed == 7 and spec.render.resolution == (64, 48)
    assert [c.azimuth for c in spec.cameras] == [0.0, 45.0]
    assert spec.model.path == "default" and spec.outputs.video == "mp4" and m.fps == 30.0
    assert spec.cameras[0].distance > 0 and spec.cameras[0].jitter.azimuth == 0.0


def test_default_cameras_are_three_ntu_views(tmp_path):
    spec = parse_spec(write_spec(tmp_path, "[motion]\nframes = 8\n"))
    assert [c.azimuth for c in spec.cameras] == [-45.0, 0.0, 45.0]
    assert spec.render.resolution == (320, 240) and spec.render.engine == "BLENDER_WORKBENCH"


@pytest.mark.parametrize(
    "text, names",
    [
        ("[motion]\nframs = 8\n", ["motion.frams", ":2", "unknown field"]),
        ("[rendr]\nengine = 'CYCLES'\n", ["rendr", "unknown table"]),
        ("[render]\nresolution = [64]\n", ["render.resolution", ":2"]),
        ("[render]\nresolution = [65, 48]\n", ["render.resolution", "even"]),
        ("[render]\nengine = 'POVRAY'\n", ["render.engine", "POVRAY"]),
        ("[motion]\nclips_per_class = 0\n", ["motion.clips_per_class"]),
        ("[motion]\npsi = [1.0, 0.5]\n", ["motion.psi"]),
        ("[motion]\nseed = 'x'\n", ["motion.seed"]),
        ("[[cameras]]\nazimuth = 0\nzoom = 2\n", ["cameras[0].zoom", ":3"]),
        ("[[cameras]]\nzoom = 1\n[[cameras]]\nazimuth = 'x'\n", ["cameras[0].zoom", ":2"]),
        ("[[cameras]]\nazimuth = 1\n[[cameras]]\nazimuth = 'x'\n", ["cameras[1].azimuth", ":4"]),
        ("[[cameras]]\njitter = { spin = 1 }\n", ["cameras[0].jitter", "spin"]),
        ("[[cameras]]\nelevation = 95\n", ["cameras[0].elevation"]),
        ("[outputs]\nvideo = 'gif'\n", ["outputs.video", "gif"]),
        ("[character]\narmature = 'Armature'\n", ["character.blend"]),
        ("[motion\n", ["not valid TOML"]),
    ],
)
def test_bad_fields_are_named(tmp_path, text, names):
    p = write_spec(tmp_path, text)
    with pytest.raises(SpecError) as err:
        parse_spec(p)
    message = str(err.value)
    assert str(p) in message
    for name in names:
        assert name in message


def test_unreadable_character_file(tmp_path):
    missing = tmp_path / "nope.blend"
    p = write_spec(tmp_path, f"[character]\nblend = '{missing}'\narmature = 'Armature'\n")
    with pytest.raises(SpecError, match=r"character\.blend.*nope\.blend"):
        parse_spec(p)
    junk = tmp_path / "junk.blend"
    junk.write_bytes(b"not a blend file")
    p = write_spec(tmp_path, "[character]\nblend = 'junk.blend'\narmature = 'Armature'\n")
    with pytest.raises(SpecError, match="junk.blend is not a .blend file"):
        parse_spec(p)


@pytest.mark.parametrize(
    "text, name",
    [
        ("[render]\nresolution = 'big'\n", "render.resolution"),
        ("[character]\nblend = 'gone.blend'\narmature = 'A'\n", "character.blend"),
    ],
)
def test_bad_spec_writes_nothing(tmp_path, text, name):
    """The command fails before creating the output folder."""
    p = write_spec(tmp_path, text)
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "kinetic_gan_addon.batch", "render", str(p), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert proc.returncode == 2
    assert name in proc.stderr
    assert not out.exists()


def test_unknown_class_is_named(tmp_path):
    spec = parse_spec(write_spec(tmp_path, MINIMAL.replace('"jump"', '"jmup"')))
    with pytest.raises(SpecError, match=r"motion\.classes.*'jmup'.*walk, jump"):
        check_classes(spec, ["walk", "jump", "run"])
    assert check_classes(parse_spec(write_spec(tmp_path, MINIMAL)), ["run", "jump", "walk"]) == [
        2,
        1,
    ]


def _plan(tmp_path, extra=""):
    text = MINIMAL.replace("clips_per_class = 1", "clips_per_class = 3") + extra
    spec = parse_spec(write_spec(tmp_path, text))
    return spec, plan.build_plan(
        spec, ["walk", "jump", "run"], check_classes(spec, ["walk", "jump", "run"])
    )


JITTER = """
[lighting]
sun_strength = [1.0, 5.0]
"""


def test_plan_is_deterministic_and_shards_partition_it(tmp_path):
    spec, full = _plan(tmp_path, JITTER)
    again = plan.build_plan(spec, ["walk", "jump", "run"], [0, 1])
    assert full == again
    assert len(full) == 6 and len({i.name for i in full}) == 6
    for n in (1, 2, 4):
        parts = [plan.shard(full, i, n) for i in range(1, n + 1)]
        merged = sorted((it for p in parts for it in p), key=lambda it: it.index)
        assert merged == full
    strengths = {it.lighting.sun_strength for it in full}
    assert len(strengths) == 6  # every clip draws its own lighting


def test_camera_jitter_is_per_clip(tmp_path):
    text = MINIMAL.replace(
        "azimuth = 45", "azimuth = 45\njitter = { azimuth = 10, distance = 0.5 }"
    )
    spec = parse_spec(write_spec(tmp_path, text, "j.toml"))
    items = plan.build_plan(spec, ["walk", "jump"], [0, 1])
    az = [it.cameras[1].azimuth for it in items]
    assert len(set(az)) == 2 and all(35 <= a <= 55 for a in az)
    assert all(it.cameras[0].azimuth == 0.0 for it in items)


def test_names_encode_class_camera_and_replication(tmp_path):
    _, full = _plan(tmp_path)
    item = full[4]  # jump, replication 2
    assert item.name == "S001P001R002A027" and item.seed == 7 + 1  # NTU's "jump up"
    assert item.video_name(item.cameras[1]) == "S001C002P001R002A027"
    assert plan.parse_shard("2/3") == (2, 3)
    with pytest.raises(ValueError, match="--shard"):
        plan.parse_shard("3/2")


def test_look_at_and_projection():
    target = np.array([0.5, -0.2, 1.0])
    ext = cameras.look_at(target, 0.0, 0.0, 4.0)
    cam_pos = -ext[:3, :3].T @ ext[:3, 3]
    np.testing.assert_allclose(cam_pos, target + [0, 4, 0], atol=1e-12)
    K = cameras.intrinsics(30.0, 36.0, 64, 48)
    uv, inside, c = cameras.project(target[None, None], K, ext, 64, 48)
    np.testing.assert_allclose(uv[0, 0], [31.5, 23.5], atol=1e-9)  # the target is the centre
    assert inside[0, 0] and c[0, 0, 2] == pytest.approx(4.0)
    # A point above the target is higher in the image (smaller v); +X is on the image's left
    # for a camera looking along -Y.
    uv2, _, _ = cameras.project(np.array([[target + [0.1, 0, 0.1]]]), K, ext, 64, 48)
    assert uv2[0, 0, 1] < 23.5 and uv2[0, 0, 0] < 31.5
    behind, inside_b, _ = cameras.project(np.array([[target + [0, 8, 0]]]), K, ext, 64, 48)
    assert not inside_b[0, 0]
    # Blender's camera looks down its -Z.
    mw = cameras.blender_matrix_world(ext)
    np.testing.assert_allclose(-mw[:3, 2], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(mw[:3, 1], [0, 0, 1], atol=1e-12)


def test_mannequin_pose_puts_bones_on_joints():
    ref = rigs.reference_rig()
    rest = ref.rest()
    lengths = np.linalg.norm(ref.tails - ref.heads, axis=1)
    rest_j = pose.rest_joints(ref.names, rest.matrices, lengths)
    rng = np.random.default_rng(3)
    # a turned, moved, rescaled body with noise: bone lengths differ from the rig's
    yaw = np.linspace(0, np.pi, 6)
    rot = np.stack(
        [[[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]] for a in yaw]
    )
    joints = (
        np.einsum("tij,vj->tvi", rot, rest_j * 1.15) + rng.normal(0, 0.03, (6, 25, 3)) + [1, 2, 0]
    )
    target = pose.target_pose(ref.names, rest.matrices, lengths, joints)
    loc, quat, scale = pose.local_channels(rest.matrices, ref.parents, target)
    fk = pose.forward(rest.matrices, ref.parents, loc, quat, scale)
    np.testing.assert_allclose(fk, target, atol=1e-6)
    J = rigs.J
    for i, bone in enumerate(ref.names):
        a, b, _ = pose.SEGMENTS[bone]
        np.testing.assert_allclose(fk[:, i, :3, 3], joints[:, J[a]], atol=1e-6)
        if bone != "Pelvis":
            tail = fk[:, i, :3, 3] + fk[:, i, :3, 1] * lengths[i]
            np.testing.assert_allclose(tail, joints[:, J[b]], atol=1e-6)
    # torso bones turn with the hips and shoulders: the Chest's x axis follows the yaw
    chest = ref.names.index("Chest")
    x_axis = fk[:, chest, :3, 0] / np.linalg.norm(fk[:, chest, :3, 0], axis=-1, keepdims=True)
    assert x_axis[0] @ x_axis[-1] < -0.8


def test_manifest_torn_line_and_finalize(tmp_path):
    manifest.append(tmp_path, {"clip": "B", "files": []})
    with open(manifest.path_of(tmp_path), "ab") as fh:
        fh.write(b'{"clip": "A", "fil')  # a row cut by a kill
    assert set(manifest.read(tmp_path)) == {"B"}
    manifest.append(tmp_path, {"clip": "A", "files": []})
    manifest.append(tmp_path, {"clip": "B", "files": [], "again": 1})
    rows = manifest.read(tmp_path)
    assert set(rows) == {"A", "B"} and rows["B"]["again"] == 1
    assert not manifest.finalize(tmp_path, ["A", "B", "C"])
    assert manifest.finalize(tmp_path, ["A", "B"])
    lines = manifest.path_of(tmp_path).read_text().splitlines()
    assert [json.loads(x)["clip"] for x in lines] == ["A", "B"]


def test_row_validity_checks_size_and_checksum(tmp_path):
    clip = tmp_path / "clips" / "X"
    clip.mkdir(parents=True)
    f = files.write_json(clip / "labels.json", {"a": 1})
    row = {"clip": "X", "files": [manifest.file_entry(tmp_path, f)]}
    assert manifest.row_is_valid(tmp_path, row)
    f.write_text('{"a": 2}\n')
    assert not manifest.row_is_valid(tmp_path, row)
    f.unlink()
    assert not manifest.row_is_valid(tmp_path, row)


def test_stale_temporary_files_are_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".labels.json.{dead.pid}.partial"
    stale.write_text("half")
    stale_dir = tmp_path / f".S001P001R001A001.{dead.pid}.partial"
    stale_dir.mkdir()
    (stale_dir / "x.mp4").write_bytes(b"1")
    alive = tmp_path / f".other.{os.getppid()}.partial"
    alive.write_text("in use")
    foreign = tmp_path / f".thesis.{dead.pid}.partial"  # a name this renderer does not make
    foreign.write_text("keep")
    deeper = tmp_path / "photos" / f".labels.json.{dead.pid}.partial"  # not at the top level
    deeper.parent.mkdir()
    deeper.write_text("keep")
    owned = {"labels.json", "S001P001R001A001", "other"}
    removed = files.remove_stale(tmp_path, owned.__contains__)
    assert set(removed) == {stale, stale_dir}
    assert alive.exists() and not stale.exists() and not stale_dir.exists()
    assert foreign.read_text() == "keep" and deeper.read_text() == "keep"


def test_png_round_trip_and_contact_sheet(tmp_path):
    rng = np.random.default_rng(0)
    tiles = [rng.integers(0, 256, (12, 16, 3), dtype=np.uint8) for _ in range(5)]
    sheet = png.contact_sheet(tiles, columns=3, pad=2)
    assert sheet.shape == (2 * 14 + 2, 3 * 18 + 2, 3)
    png.write(tmp_path / "s.png", sheet)
    np.testing.assert_array_equal(png.read(tmp_path / "s.png"), sheet)
    np.testing.assert_array_equal(sheet[2:14, 2:18], tiles[0])


def test_mp4_parser_rejects_truncated_file(tmp_path):
    p = tmp_path / "x.mp4"
    p.write_bytes(b"\x00\x00\x00\x18ftypisom\x00\x00\x02\x00isomiso2\x00\x00\x10\x00moov")
    with pytest.raises(mp4.MP4Error):
        mp4.video_info(p)


def test_pyskl_split_is_stable():
    assert pyskl.is_val("S001P001R001A001", 0.0) is False
    picks = [pyskl.is_val(f"S001P001R{r:03d}A001", 0.2) for r in range(1, 501)]
    assert 0.12 < np.mean(picks) < 0.28
    assert picks == [pyskl.is_val(f"S001P001R{r:03d}A001", 0.2) for r in range(1, 501)]


@pytest.mark.parametrize("path", sorted((REPO / "examples").glob("*.toml")), ids=lambda p: p.name)
def test_examples_are_valid_specs(path):
    spec = parse_spec(path)
    assert spec.motion.frames >= 1 and spec.cameras


def test_blender_entry_finds_its_package(tmp_path):
    """Run as a plain script (as ``blender -P`` does): it imports its package by location."""
    spec = write_spec(
        tmp_path, MINIMAL.replace("[motion]", "[model]\npath = 'missing.safetensors'\n\n[motion]")
    )
    script = REPO / "kinetic_gan_addon" / "batch" / "blender_entry.py"
    proc = subprocess.run(
        [sys.executable, str(script), "--", str(spec), "--out", str(tmp_path / "o"), "--dry-run"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    # it got as far as loading the model named in the spec, through the package's own CLI
    assert proc.returncode == 2, proc.stderr
    assert "model.path" in proc.stderr and "missing.safetensors" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_clips_of_any_length_are_accepted_up_to_the_request_bound(tmp_path):
    from kinetic_gan_addon.batch.core.motion import ModelInfo, check_length
    from model_runtime.compose import MAX_FRAMES

    info = ModelInfo(["walk"], fps=30.0, t_size=32, model_id="m", model_hash="h")
    check_length(parse_spec(write_spec(tmp_path, "[motion]\nframes = 64\n")), info)
    check_length(parse_spec(write_spec(tmp_path, "[motion]\nframes = 300\nfps = 10\n")), info)
    too_long = f"[motion]\nframes = {MAX_FRAMES + 1}\n"
    with pytest.raises(SpecError, match=rf"motion\.frames.*1\.\.{MAX_FRAMES}"):
        check_length(parse_spec(write_spec(tmp_path, too_long)), info)


def test_output_folder_of_another_spec_is_refused(tmp_path):
    from kinetic_gan_addon.batch.core import driver

    (tmp_path / "m.safetensors").write_bytes(b"weights one")
    text = "[model]\npath = 'm.safetensors'\n\n" + MINIMAL
    out = tmp_path / "out"
    out.mkdir()
    driver._check_out_dir(out, parse_spec(write_spec(tmp_path, text)))
    driver._check_out_dir(out, parse_spec(write_spec(tmp_path, text, "same.toml")))
    manifest.append(out, {"clip": "S001P001R001A001", "files": []})  # a finished clip
    other = parse_spec(write_spec(tmp_path, text.replace("seed = 7", "seed = 8"), "b.toml"))
    with pytest.raises(driver.OutDirError, match="different spec.*seed"):
        driver._check_out_dir(out, other)
    (tmp_path / "m.safetensors").write_bytes(b"weights two")  # the same path, retrained
    with pytest.raises(driver.OutDirError, match="different spec.*model_sha256"):
        driver._check_out_dir(out, parse_spec(write_spec(tmp_path, text)))


def _flat(record: dict) -> dict:
    """A spec.json record as versions before the spec's tables wrote it: every field at the top,
    ``model`` the path and ``character_kind`` the kind."""
    renamed = {("model", "path"): "model", ("character", "kind"): "character_kind"}
    flat = {}
    for table, value in record.items():
        if isinstance(value, dict):
            flat.update({renamed.get((table, k), k): v for k, v in value.items()})
        else:
            flat[table] = value
    return flat


def test_a_flat_record_of_an_older_version_is_the_same_spec(tmp_path):
    from kinetic_gan_addon.batch.core import driver

    (tmp_path / "m.safetensors").write_bytes(b"weights")
    spec = parse_spec(write_spec(tmp_path, "[model]\npath = 'm.safetensors'\n\n" + MINIMAL))
    out = tmp_path / "out"
    out.mkdir()
    driver._check_out_dir(out, spec)
    record = out / driver.SPEC_RECORD
    nested = json.loads(record.read_text())
    assert nested["model"]["path"] == "m.safetensors" and nested["motion"]["seed"] == 7
    manifest.append(out, {"clip": "S001P001R001A001", "files": []})  # a finished clip
    record.write_text(json.dumps(_flat(nested)))
    driver._check_out_dir(out, spec)  # the same spec: resumed, the record in today's shape
    assert json.loads(record.read_text()) == nested
    record.write_text(json.dumps({**_flat(nested), "seed": 8, "engine": "CYCLES"}))
    with pytest.raises(driver.OutDirError, match=r"differs in: motion\.seed, render\.engine\)"):
        driver._check_out_dir(out, spec)


def test_a_record_from_before_a_field_existed_is_the_same_spec_at_its_default(tmp_path):
    """A data set made before ``[outputs] masks`` (or any later field) existed resumes with the
    same spec; a spec that sets the new field away from its default is another data set."""
    from kinetic_gan_addon.batch.core import driver

    (tmp_path / "m.safetensors").write_bytes(b"weights")
    text = "[model]\npath = 'm.safetensors'\n\n" + MINIMAL
    spec = parse_spec(write_spec(tmp_path, text))
    out = tmp_path / "out"
    out.mkdir()
    driver._check_out_dir(out, spec)
    record = out / driver.SPEC_RECORD
    old = json.loads(record.read_text())
    for key in ("masks", "depth", "visibility"):
        del old["outputs"][key]
    record.write_text(json.dumps(old))
    manifest.append(out, {"clip": "S001P001R001A001", "files": []})  # a finished clip
    driver._check_out_dir(out, spec)  # resumed
    record.write_text(json.dumps(old))
    masked = parse_spec(write_spec(tmp_path, text + "\n[outputs]\nmasks = true\n", "m.toml"))
    with pytest.raises(driver.OutDirError, match=r"differs in: outputs\.masks\)"):
        driver._check_out_dir(out, masked)


def test_docs_table_and_full_example_follow_the_schema():
    """docs/BATCH.md's table of the spec is what the schema renders, and examples/full.toml has
    every field of every table under that table: set, or commented out where the field's default
    is none (a user character, the model's T, the engine's samples, sequences)."""
    import dataclasses
    import re

    from kinetic_gan_addon.batch.core.spec import TABLES, schema_markdown

    lines = (REPO / "docs" / "BATCH.md").read_text(encoding="utf-8").splitlines()
    start = lines.index("| table | fields (default) |")
    end = next(i for i in range(start, len(lines)) if not lines[i].startswith("|"))
    assert "\n".join(lines[start:end]) + "\n" == schema_markdown()
    full = REPO / "examples" / "full.toml"
    sections: dict[str, str] = {}
    table = ""
    for line in full.read_text(encoding="utf-8").splitlines():
        head = re.match(r"\[\[?(\w+)\]\]?$", line)
        table = head[1] if head else table
        sections[table] = sections.get(table, "") + line + "\n"
    for name, (cls, _) in TABLES.items():
        for f in dataclasses.fields(cls):
            comment = "# " if f.default is None or f.default == () else ""
            assert re.search(rf"^{comment}{f.name} =", sections.get(name, ""), re.M), (name, f.name)
    spec = parse_spec(full)
    assert spec.cameras[2].shake_hz == 1.0 and spec.motion.implausible == "redraw"


def test_demo_spec_fits_the_bundled_model():
    """`make demo` needs the bundled model's classes and length (checked once the model exists)."""
    from kinetic_gan_addon.batch.core import driver

    if not (REPO / "models" / "cmu_default.safetensors").is_file():
        pytest.skip("the bundled model models/cmu_default.safetensors is not there yet")
    p = driver.prepare(REPO / "examples" / "demo.toml")
    assert len(p.plan) == 4 and {i.class_name for i in p.plan} == {"walk", "jump"}


def test_implausible_draws_are_redrawn_deterministically(tmp_path):
    from model_support import random_bones_generator

    from kinetic_gan_addon.batch.core import motion
    from kinetic_gan_addon.deps import model_runtime, submodule

    quality = submodule("model_runtime.quality")
    request = submodule("model_runtime.request")
    # a random bone-output body: some of its draws sink onto the floor (quality.sink)
    path = random_bones_generator(tmp_path / "wild.safetensors", ["walk", "jump"], seed=2)
    g = model_runtime.load_generator(path, backend="numpy")
    info = motion.ModelInfo(list(g.classes), float(g.config.fps), int(g.config.t_size), "m", "h")
    walk = 0
    draws = [motion.plausible_clip_joints(g, info, walk, s, 1.0, 32, 30.0, redraw=False).joints
             for s in range(40)]  # fmt: skip
    bad = [s for s, j in enumerate(draws) if quality.implausible(j[None])]
    good = [s for s in range(40) if s not in bad]
    assert bad and good, "the wild model gives both plausible and implausible draws"
    s = bad[0]
    d = motion.plausible_clip_joints(g, info, walk, s, 1.0, 32, 30.0)
    assert d.redraws >= 1 and d.motion_seed == s + d.redraws * request.REDRAW_STRIDE
    assert not quality.implausible(d.joints[None])
    again = motion.plausible_clip_joints(g, info, walk, s, 1.0, 32, 30.0)
    assert np.array_equal(again.joints, d.joints)  # same clip on every machine and shard
    kept = motion.plausible_clip_joints(g, info, walk, s, 1.0, 32, 30.0, redraw=False)
    assert kept.redraws == 0 and np.array_equal(kept.joints, draws[s])
    assert motion.plausible_clip_joints(g, info, walk, good[0], 1.0, 32, 30.0).redraws == 0


def test_implausible_option_is_checked(tmp_path):
    spec = parse_spec(write_spec(tmp_path, MINIMAL))
    assert spec.motion.implausible == "redraw"
    text = MINIMAL.replace("[motion]", '[motion]\nimplausible = "skip"')
    with pytest.raises(SpecError, match=r"implausible.*expected one of redraw, keep"):
        parse_spec(write_spec(tmp_path, text, "bad.toml"))


def test_occluders_are_drawn_from_their_own_stream(tmp_path):
    """Boxes per clip within the spec's ranges, each towards one of the cameras; a spec with
    occluders draws every other value exactly as the same spec without them."""
    plain = parse_spec(write_spec(tmp_path, MINIMAL))
    occ = "\n[occluders]\ncount = [1, 3]\ndistance = [0.8, 1.2]\nheight = 1.0\n"
    boxed = parse_spec(write_spec(tmp_path, MINIMAL + occ, "b.toml"))
    names = ["walk", "jump", "run"]
    a = plan.build_plan(plain, names, [0, 1, 2])
    b = plan.build_plan(boxed, names, [0, 1, 2])
    assert all(item.occluders == () for item in a)
    for x, y in zip(a, b, strict=True):
        assert (x.psi, x.cameras, x.lighting, x.seed) == (y.psi, y.cameras, y.lighting, y.seed)
        assert 1 <= len(y.occluders) <= 3
        for o in y.occluders:
            assert 0.8 <= o.distance <= 1.2 and o.size[2] == 1.0
            cam = next(c for c in y.cameras if c.index == o.toward_camera)
            assert abs(o.azimuth - cam.azimuth) <= boxed.occluders.spread
    assert [i.occluders for i in b] == [
        i.occluders for i in plan.build_plan(boxed, names, [0, 1, 2])
    ]
    assert len({len(i.occluders) for i in plan.build_plan(boxed, names, list(range(3)) * 4)}) > 1
    for bad, where in (
        ("count = 1.5", "count"),
        ("count = 9", "count"),
        ("distance = 0.1", "distance"),
    ):
        with pytest.raises(SpecError, match=f"occluders.{where}"):
            parse_spec(write_spec(tmp_path, MINIMAL + f"\n[occluders]\n{bad}\n", "bad.toml"))
