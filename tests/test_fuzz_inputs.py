"""Fuzzing the readers with mutated real files (fixed seed, small budget).

Every mutation of a valid file must end in success or in the reader's own error class: a raw
traceback (any other exception), a hang past the deadline, a non-finite number in what was read,
or a changed file that the batch renderer does not own fails the test.
"""

import math
import os
import re
import shutil
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from batch_support import MINIMAL, random_model
from bvh_support import BVH
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinetic_gan_addon.batch.core import driver, files, limits
from kinetic_gan_addon.batch.core.spec import SpecError, parse_spec
from model_runtime.checkpoint import CheckpointError, load_checkpoint
from model_runtime.data import ntu_skeleton as ns
from model_runtime.data.bvh import read_bvh
from model_runtime.data.errors import BvhError, SkeletonFormatError

FUZZ = settings(
    max_examples=80,
    deadline=3000,  # ms per example: a reader that hangs fails here
    derandomize=True,  # a fixed seed: the same examples on every run
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    database=None,
)

# one mutation: (kind, position as a fraction of the length, a byte or a string)
EDIT = st.tuples(
    st.sampled_from(["flip", "insert", "delete", "truncate", "token", "word", "word", "word"]),
    st.floats(0.0, 1.0),
    st.integers(0, 255),
    st.sampled_from(["nan", "inf", "-1", "1e308", "³", "--5", "3.7", "\ufeff", "{", "]", "\x00",
                     "99999999999999999999", "", " ", "\n"]),
)  # fmt: skip


def _replace_word(data: bytes, where: float, token: str) -> bytes:
    """Replace the whitespace-separated word at ``where`` (a fraction of the word count)."""
    spans = [m.span() for m in re.finditer(rb"[^ \t\r\n]+", data)]
    if not spans:
        return data
    a, z = spans[min(int(where * len(spans)), len(spans) - 1)]
    return data[:a] + token.encode("utf-8") + data[z:]


def mutate(data: bytes, edits) -> bytes:
    b = bytearray(data)
    for kind, where, byte, token in edits:
        i = min(int(where * len(b)), max(len(b) - 1, 0))
        if kind == "word":
            b = bytearray(_replace_word(bytes(b), where, token))
        elif kind == "flip" and b:
            b[i] = byte
        elif kind == "insert":
            b[i:i] = bytes([byte])
        elif kind == "delete" and b:
            del b[i]
        elif kind == "truncate":
            del b[i:]
        elif kind == "token":
            b[i:i] = token.encode("utf-8")
    return bytes(b)


def _finite(obj) -> bool:
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, np.ndarray):
        return obj.dtype.kind not in "fc" or bool(np.isfinite(obj).all())
    if isinstance(obj, dict):
        return all(_finite(v) for v in obj.values())
    if isinstance(obj, list | tuple):
        return all(_finite(v) for v in obj)
    return True


@FUZZ
@given(edits=st.lists(EDIT, min_size=1, max_size=4))
def test_bvh_reader(tmp_path, edits):
    p = tmp_path / "m.bvh"
    p.write_bytes(mutate(BVH.encode(), edits))
    try:
        bvh = read_bvh(p)
    except BvhError:
        return
    assert np.isfinite(bvh.motion).all() and np.isfinite(bvh.offsets).all()


@pytest.fixture(scope="module")
def skeleton_bytes(tmp_path_factory):
    rng = np.random.default_rng(0)
    p = tmp_path_factory.mktemp("ntu") / "S001C001P001R001A001.skeleton"
    cam = rng.uniform(-0.5, 0.5, (3, 25, 3)) + [0, 0, 3.0]
    ns.write_skeleton(p, [[ns.body_from_xyz(f, 72057594037931101)] for f in cam])
    return p.read_bytes()


@FUZZ
@given(edits=st.lists(EDIT, min_size=1, max_size=4))
def test_ntu_skeleton_reader(tmp_path, skeleton_bytes, edits):
    p = tmp_path / "S001C001P001R001A001.skeleton"
    p.write_bytes(mutate(skeleton_bytes, edits))
    try:
        frames = ns.read_skeleton(p)
    except SkeletonFormatError:
        return
    for bodies in frames:
        for b in bodies:
            assert np.isfinite(b.joints).all() and isinstance(b.body_id, int)
    if frames:  # what was read writes back and reads back the same
        ns.write_skeleton(tmp_path / "again.skeleton", frames)
        again = ns.read_skeleton(tmp_path / "again.skeleton")
        assert [[x.body_id for x in f] for f in again] == [[x.body_id for x in f] for f in frames]


@pytest.fixture(scope="module")
def model_bytes(tmp_path_factory):
    return random_model(tmp_path_factory.mktemp("model") / "tiny.safetensors").read_bytes()


@FUZZ
@given(
    edits=st.lists(EDIT, min_size=1, max_size=3),
    header=st.booleans(),
)
def test_checkpoint_reader(tmp_path, model_bytes, edits, header):
    # mutations inside the JSON header reach the config checks; elsewhere, the tensor bytes
    n = int.from_bytes(model_bytes[:8], "little")
    if header:
        edits = [(k, 8 / len(model_bytes) + w * n / len(model_bytes), b, t) for k, w, b, t in edits]
    p = tmp_path / "m.safetensors"
    p.write_bytes(mutate(model_bytes, edits))
    try:
        ck = load_checkpoint(p, use_torch=False)
    except CheckpointError:
        return
    assert _finite(ck.params) and _finite(asdict(ck.config))
    if ck.w_mean is not None:
        assert np.isfinite(ck.w_mean).all()


@pytest.fixture(scope="module")
def spec_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("spec")
    shutil.copy(random_model(root / "src.safetensors"), root / "tiny.safetensors")
    return root


@FUZZ
@given(edits=st.lists(EDIT, min_size=1, max_size=4))
def test_spec_reader(spec_dir, edits):
    text = "[model]\npath = 'tiny.safetensors'\n\n" + MINIMAL
    p = spec_dir / f"fuzz{os.getpid()}.toml"
    p.write_bytes(mutate(text.encode(), edits))
    try:
        try:
            spec = parse_spec(p)
        except UnicodeDecodeError:
            return  # the driver turns this into a SpecError (test_batch_spec_limits)
        limits.check_spec(spec)
    except SpecError:
        return
    assert _finite(asdict(spec))


NAMES = st.sampled_from(
    ["manifest.jsonl", "spec.json", "contact_sheet.png", "pyskl_2d.pkl", "clips", "photos",
     "S001P001R001A001", "notes.txt", ".manifest.jsonl.{pid}.partial", ".thesis.{pid}.partial",
     ".S001P001R001A001.{pid}.partial", ".labels.json.{pid}.partial", ".x.1.partial"]
)  # fmt: skip


@pytest.fixture(scope="module")
def prepared(spec_dir):
    p = spec_dir / "ok.toml"
    p.write_text("[model]\npath = 'tiny.safetensors'\n\n" + MINIMAL, encoding="utf-8")
    return driver.prepare(p)


def _tree(root: Path) -> dict:
    return {
        q.relative_to(root).as_posix(): (None if q.is_dir() else q.read_bytes())
        for q in sorted(root.rglob("*"))
    }


@settings(FUZZ, max_examples=40)
@given(
    paths=st.lists(st.lists(NAMES, min_size=1, max_size=3), min_size=1, max_size=6),
    marked=st.booleans(),
)
def test_unrelated_files_are_never_touched(tmp_path_factory, prepared, paths, marked):
    out = tmp_path_factory.mktemp("out")
    dead = 2**22 + 12345  # above the usual pid range: no such process
    if marked:
        driver.open_out_dir(out, prepared, open(os.devnull, "w"))
    for parts in paths:
        q = out.joinpath(*(x.format(pid=dead) for x in parts))
        if any(p.exists() and not p.is_dir() for p in [*q.parents, q]):
            continue
        q.parent.mkdir(parents=True, exist_ok=True)
        if not q.exists():
            q.write_bytes(b"user data " + q.name.encode())
    before = _tree(out)
    try:
        driver.open_out_dir(out, prepared, open(os.devnull, "w"))
    except driver.OutDirError:
        assert not marked and _tree(out) == before
        return
    after = _tree(out)
    gone = set(before) - set(after)
    for name in gone:  # only this renderer's own temporary names, at the levels it owns
        parts = name.split("/")
        target = files.temp_target(parts[-1] if len(parts) <= 2 else "")
        owned = (len(parts) == 1 and target and target[0] in driver.TOP_NAMES) or (
            len(parts) == 2 and parts[0] == "clips" and target and driver.CLIP_NAME.match(target[0])
        )
        inside = any(name.startswith(g + "/") for g in gone if g != name)
        assert owned or inside, name
    for name, data in after.items():
        if name in before:
            assert before[name] == data or name == driver.SPEC_RECORD, name
