"""Every spec value is checked before anything is written: non-finite numbers, seeds, counts,
frame rates; a dry run of any size is quick; a damaged manifest row is redone, not a crash."""

import dataclasses
import json
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from batch_support import MINIMAL, random_model

from kinetic_gan_addon.batch.core import driver, files, manifest
from kinetic_gan_addon.batch.core.plan import build_plan, plan_items
from kinetic_gan_addon.batch.core.spec import SpecError, parse_spec
from kinetic_gan_addon.deps import submodule

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return random_model(tmp_path_factory.mktemp("limits") / "tiny.safetensors")


def _spec(tmp_path, model, extra_motion="", tail="", name="spec.toml"):
    text = f"[model]\npath = '{model}'\n\n" + MINIMAL.replace(
        "seed = 7\n", "seed = 7\n" + extra_motion
    )
    p = tmp_path / name
    p.write_text(text + textwrap.dedent(tail), encoding="utf-8")
    return p


def _cli(*args, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "kinetic_gan_addon.batch", *map(str, args)],
        capture_output=True, text=True, cwd=REPO, timeout=timeout,
    )  # fmt: skip


S = "seed = 7\n"
R = "resolution = [64, 48]\n"
C = "[[cameras]]\nazimuth = 45\n"
BAD = [
    (S, "seed = -1\n", "motion.seed"),
    (S, f"seed = {2**60}\n", "motion.seed"),
    (S, S + "psi = inf\n", "motion.psi"),
    (S, S + "psi = nan\n", "motion.psi"),
    (S, S + "psi = [0.5, inf]\n", "motion.psi"),
    (S, S + "fps = 100000\n", "motion.fps"),
    ("clips_per_class = 1\n", "clips_per_class = 100000000\n", "motion.clips_per_class"),
    (R, R + "samples = 100000000\n", "render.samples"),
    (C, C + "jitter = { azimuth = inf }\n", "cameras[1].jitter"),
    (C, C + "jitter = { height = nan }\n", "cameras[1].jitter"),
    (C, C + "\n[lighting]\nsun_strength = inf\n", "lighting.sun_strength"),
    (C, C + "\n[lighting]\nbackground_value = nan\n", "lighting.background_value"),
    (C, C + "\n[lighting]\nsun_azimuth = [0, 1e300]\n", "lighting.sun_azimuth"),
]


@pytest.mark.parametrize("old, new, field", BAD, ids=[f"{b[2]}:{b[1].split()[-1]}" for b in BAD])
def test_bad_values_are_named_before_the_model_is_read(tmp_path, model, old, new, field):
    p = _spec(tmp_path, model)
    assert old in p.read_text()
    p.write_text(p.read_text().replace(old, new))
    start = time.perf_counter()
    with pytest.raises(SpecError, match=rf"{re.escape(str(p))}:\d+: {re.escape(field)}"):
        driver.prepare(p)
    assert time.perf_counter() - start < 5


def test_t_size_is_reported_under_its_own_field(tmp_path, model):
    p = _spec(tmp_path, model)
    p.write_text(p.read_text().replace("[model]\n", "[model]\nt_size = 20\n"))
    with pytest.raises(SpecError, match=r"model\.t_size: expected a multiple of 16"):
        driver.prepare(p)


def test_model_with_nan_normalisation_is_refused_at_load(tmp_path, model):
    st = submodule("model_runtime.safetensors_io")
    tensors, meta = st.read_safetensors(model)
    cfg = json.loads(meta["config"])
    cfg["norm_min"] = [float("nan"), 0.0, 0.0]
    bad = st.write_safetensors(
        tmp_path / "nan.safetensors", tensors, {**meta, "config": json.dumps(cfg)}
    )
    out = tmp_path / "out"
    proc = _cli("render", _spec(tmp_path, bad), "--out", out, "--dry-run")
    assert proc.returncode == 2 and "model.path" in proc.stderr and "norm_min" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()


def test_refused_spec_writes_nothing_and_exits_2(tmp_path, model):
    p = _spec(tmp_path, model, "psi = inf\n")
    out = tmp_path / "out"
    proc = _cli("render", p, "--out", out)
    assert proc.returncode == 2 and "motion.psi" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


def test_spec_that_is_not_utf8(tmp_path, model):
    p = _spec(tmp_path, model)
    p.write_bytes(p.read_bytes().replace(b"walk", b"w\xe9lk"))
    proc = _cli("render", p, "--out", tmp_path / "out", "--dry-run")
    assert proc.returncode == 2 and "not UTF-8" in proc.stderr and "Traceback" not in proc.stderr


def test_dry_run_of_a_huge_plan_is_quick(tmp_path, model):
    p = _spec(tmp_path, model)
    p.write_text(p.read_text().replace("clips_per_class = 1", "clips_per_class = 1000000"))
    start = time.perf_counter()
    proc = _cli("render", p, "--out", tmp_path / "out", "--dry-run", "--shard", "2/3", timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert time.perf_counter() - start < 30
    assert "clips     666667 of 2000000" in proc.stdout and "… and 666617 more" in proc.stdout
    assert not (tmp_path / "out").exists()


def test_plan_items_are_the_items_of_the_full_plan(tmp_path, model):
    spec = parse_spec(_spec(tmp_path, model, tail="\n[[cameras]]\njitter = { azimuth = 5 }\n"))
    motion = dataclasses.replace(spec.motion, clips_per_class=7, psi=(0.5, 1.0))
    spec = dataclasses.replace(spec, motion=motion)
    full = build_plan(spec, ["walk", "jump", "run"], [2, 0])
    assert plan_items(spec, ["walk", "jump", "run"], [2, 0], [13, 0, 8]) == [
        full[13],
        full[0],
        full[8],
    ]


@pytest.mark.parametrize(
    "row",
    [
        {"clip": "S001P001R001A001", "files": [{"path": 3, "bytes": 1, "sha256": "x"}]},
        {"clip": "S001P001R001A001", "files": [{"path": "a", "bytes": "1", "sha256": "x"}]},
        {
            "clip": "S001P001R001A001",
            "files": [{"path": "../../etc/passwd", "bytes": 1, "sha256": "x"}],
        },
        {"clip": "S001P001R001A001", "files": [{"path": "a.mp4", "bytes": 1, "sha256": "x"}]},
        {"clip": "S001P001R001A001", "files": "labels.json"},
        {"clip": "S001P001R001A001", "files": [None]},
        {"clip": 5, "files": []},
    ],
)
def test_manifest_rows_of_the_wrong_shape_are_not_valid(tmp_path, row):
    (tmp_path / "a").write_bytes(b"x")
    (tmp_path / "a.mp4").write_bytes(b"x")
    assert not manifest.row_is_valid(tmp_path, row)
    (tmp_path / manifest.NAME).write_text(json.dumps(row) + "\n")
    rows = manifest.read(tmp_path)
    assert all(not manifest.row_is_valid(tmp_path, r) for r in rows.values())


def test_no_nan_or_infinity_in_json_outputs(tmp_path):
    with pytest.raises(ValueError):
        files.write_json(tmp_path / "labels.json", {"sun": float("inf")})
    with pytest.raises(ValueError):
        manifest.row_bytes({"psi": float("nan")})
    assert not (tmp_path / "labels.json").exists()
    assert files.json_bytes({"a": np.float64(1.5).item()}) == b'{\n  "a": 1.5\n}\n'
