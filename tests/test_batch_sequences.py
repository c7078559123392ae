"""Untrimmed clips ([motion] sequences): spec validation, the plan's drawn segments, and an
end-to-end render whose per-frame labels reach labels_per_frame.npy, labels.json, the manifest
and the PYSKL pickles."""

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from batch_support import random_model

from kinetic_gan_addon.batch.core.plan import build_plan
from kinetic_gan_addon.batch.core.spec import SpecError, check_classes, parse_spec

REPO = Path(__file__).resolve().parents[1]
SEQ = """\
[model]
path = "{model}"
backend = "numpy"

[motion]
clips_per_class = 2
seed = 5
sequences = [
  [{{ class = "walk", frames = [6, 10] }}, {{ class = "jump", frames = 5 }}],
  [{{ class = "jump", frames = 4 }}, {{ class = "run", frames = 3 }}, {{ class = "walk", frames = 4 }}],
]

[render]
engine = "BLENDER_WORKBENCH"
resolution = [64, 48]

[[cameras]]
azimuth = 0

[dataset]
action_ids = "class"
"""


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory):
    root = tmp_path_factory.mktemp("seq")
    model = random_model(root / "tiny.safetensors")
    path = root / "seq.toml"
    path.write_text(SEQ.format(model=model), encoding="utf-8")
    return path


def test_plan_draws_segments_within_their_ranges(spec_path):
    spec = parse_spec(spec_path)
    names = ["walk", "jump", "run"]
    units = check_classes(spec, names)
    assert units == [((0, (6, 10)), (1, (5, 5))), ((1, (4, 4)), (2, (3, 3)), (0, (4, 4)))]
    plan = build_plan(spec, names, units)
    assert len(plan) == 4 and len({i.name for i in plan}) == 4
    for item in plan[:2]:
        (c0, n0), (c1, n1) = item.segments
        assert (c0, c1, n1) == (0, 1, 5) and 6 <= n0 <= 10 and item.frames == n0 + 5
        assert item.frame_classes().tolist() == [0] * n0 + [1] * 5
    assert [n for _, n in plan[2].segments] == [4, 3, 4] and plan[2].frames == 11
    assert plan == build_plan(spec, names, units)  # deterministic


@pytest.mark.parametrize(
    "seq, field",
    [('[[{ class = "walk" }]]', r"sequences\[0\]\[0\]"),
     ('[[{ class = "walk", frames = 0 }]]', "frames"),
     ('[[{ class = "walk", frames = [9, 3] }]]', "frames"),
     ("[[]]", r"sequences\[0\]"),
     ('[[{ class = "fly", frames = 9 }]]', "unknown class 'fly'")],
)  # fmt: skip
def test_bad_sequences_name_the_field(tmp_path, seq, field):
    p = tmp_path / "s.toml"
    p.write_text(f"[motion]\nsequences = {seq}\n", encoding="utf-8")
    with pytest.raises(SpecError, match=field):
        check_classes(parse_spec(p), ["walk", "jump"])


def test_untrimmed_clips_carry_per_frame_labels(spec_path, tmp_path):
    pytest.importorskip("bpy")
    out = tmp_path / "out"
    env = dict(os.environ)
    proc = subprocess.run(
        [sys.executable, "-m", "kinetic_gan_addon.batch", "render", str(spec_path), "--out",
         str(out)], capture_output=True, text=True, cwd=REPO, env=env, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    assert len(rows) == 4
    ann = pickle.loads((out / "pyskl_3d.pkl").read_bytes())["annotations"]
    by_dir = {a["frame_dir"]: a for a in ann}
    for row in rows:
        folder = out / "clips" / row["clip"]
        lab = json.loads((folder / "labels.json").read_text())
        per_frame = np.load(folder / "labels_per_frame.npy")
        joints = np.load(folder / "joints3d.npy")
        assert len(per_frame) == len(joints) == lab["frames"] == row["frames"]
        segs = lab["segments"]
        assert segs[0]["start"] == 0 and segs[-1]["end"] == lab["frames"]
        for s in segs:
            assert (per_frame[s["start"] : s["end"]] == s["class_id"]).all()
        counts = {str(c): int(n) for c, n in zip(*np.unique(per_frame, return_counts=True))}
        assert row["frames_per_class"] == counts
        for sample in row["samples"]:
            assert np.array_equal(by_dir[sample]["frame_labels"], per_frame)
