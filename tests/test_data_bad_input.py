"""``prepare``'s answers to bad input (docs/INPUT.md): ``--skip-bad``, out-of-range options and
frame rates, byte-order marks, absurdly deep BVH hierarchies."""

from __future__ import annotations

import gc
import lzma
import time

import numpy as np
import pytest
from skeleton_support import write_rig

from model_runtime.data import dataset
from model_runtime.data.__main__ import main
from model_runtime.data.bvh import MAX_DEPTH, parse_bvh
from model_runtime.data.cmu import read_clip
from model_runtime.data.errors import BvhError, LabelsError
from model_runtime.data.humanoid import MAX_JOINTS
from model_runtime.data.labels import read_labels

HEADER = "file,subject,action,description,fps,frames\n"


@pytest.fixture(scope="module")
def clip_text(shared_dir):
    with lzma.open(shared_dir / "data" / "cmu_daz_bvh" / "bvh" / "02" / "02_01.bvh.xz", "rt") as f:
        return f.read()


def _folder(tmp_path, files: dict[str, str], rows: list[str] | None = None, bom=False):
    """``tmp/data/<name>`` files and ``tmp/data/sub/labels.csv`` listing them (walk, 120 fps)."""
    (tmp_path / "data" / "sub").mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (tmp_path / "data" / name).write_text(text, encoding="utf-8")
    if rows is None:
        rows = [f"data/{name},2,walk,walk,120,344" for name in files]
    text = HEADER + "".join(r + "\n" for r in rows)
    (tmp_path / "data" / "sub" / "labels.csv").write_bytes(
        (b"\xef\xbb\xbf" if bom else b"") + text.encode()
    )
    return tmp_path / "data" / "sub"


def _prepare(source, out, *extra):
    return main(["prepare", "--source", str(source), "--out", str(out), "--min-clips", "1",
                 "--split", "none", "--no-progress", *extra])  # fmt: skip


def _chain(n: int) -> str:
    out = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0", "CHANNELS 3 Xposition Yposition Zposition"]
    for i in range(1, n):
        out += [f"JOINT j{i}", "{", "OFFSET 0 1 0"]
    out += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * n
    return "\n".join(out + ["MOTION", "Frames: 1", "Frame Time: 0.01", "0 0 0"]) + "\n"


def _wide(n: int) -> str:
    out = [
        "HIERARCHY",
        "ROOT root",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 3 Xposition Yposition Zposition",
    ]
    for i in range(n):
        out += [f"JOINT j{i}", "{", "OFFSET 0 1 0", "End Site", "{", "OFFSET 0 1 0", "}", "}"]
    return "\n".join(out + ["}", "MOTION", "Frames: 1", "Frame Time: 0.01", "0 0 0"]) + "\n"


# --skip-bad


@pytest.fixture
def mixed(tmp_path, clip_text):
    """One good clip, a truncated one, a single chain, and a row naming a missing file."""
    files = {"good.bvh": clip_text, "cut.bvh": clip_text[: len(clip_text) // 2]}
    names = [f"seg{i}" for i in range(12)]
    src = _folder(tmp_path, files, [f"data/{n},2,walk,walk,120,344" for n in
                                    ("good.bvh", "cut.bvh", "chain.bvh", "gone.bvh")])  # fmt: skip
    write_rig(tmp_path / "data" / "chain.bvh", names, list(range(-1, 11)),
              [(0, 0, 0.15 * i) for i in range(12)])  # fmt: skip
    return src


def test_without_skip_bad_the_first_bad_input_is_the_error(mixed, tmp_path, capsys):
    out = tmp_path / "d.npz"
    assert _prepare(mixed, out) == 2
    err = capsys.readouterr().err
    assert "labels.csv, line 5: data/gone.bvh does not exist" in err  # rows are checked first
    assert not out.exists()
    (mixed / "labels.csv").write_text(HEADER + "data/good.bvh,2,walk,walk,120,344\n"
                                      "data/cut.bvh,2,walk,walk,120,344\n")  # fmt: skip
    assert _prepare(mixed, out) == 2
    err = capsys.readouterr().err
    assert "cut.bvh, line " in err and "truncated" in err and not out.exists()


def test_skip_bad_lists_each_skipped_input_and_keeps_the_rest(mixed, tmp_path, capsys):
    out = tmp_path / "d.npz"
    assert _prepare(mixed, out, "--skip-bad") == 0
    printed = capsys.readouterr().out
    lines = printed.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("skipped 3 bad input(s)"))
    listed = lines[at + 1 : at + 4]
    assert any("labels.csv, line 5: data/gone.bvh does not exist" in ln for ln in listed), listed
    assert any("cut.bvh, line " in ln and "truncated" in ln for ln in listed), listed
    assert any("chain.bvh: not a humanoid skeleton" in ln for ln in listed), listed
    with np.load(out, allow_pickle=False) as d:
        assert list(d["clips"]) == ["good"]


def test_skip_bad_with_nothing_left_is_still_an_error(tmp_path, capsys, clip_text):
    src = _folder(tmp_path, {"cut.bvh": clip_text[:5000]})
    assert _prepare(src, tmp_path / "d.npz", "--skip-bad") == 2
    assert "no class has enough clips" in capsys.readouterr().err


# --test-fraction, --fps, labels fps


@pytest.mark.parametrize("value", ["5", "-1", "nan", "0", "1", "inf", "x"])
def test_test_fraction_outside_0_1_is_refused(tmp_path, capsys, value):
    with pytest.raises(SystemExit) as e:
        _prepare(tmp_path, tmp_path / "d.npz", "--test-fraction", value)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "argument --test-fraction" in err and value in err
    if value != "x":
        assert "between 0 and 1" in err


def test_options_refuse_a_bad_test_fraction_and_fps():
    for bad in (0.0, 1.0, 5.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="test fraction"):
            dataset.Options(test_fraction=bad)
    for bad in (0.0, float("inf"), float("nan"), 1e12):
        with pytest.raises(ValueError, match="fps must be from 1 to 1000"):
            dataset.Options(fps=bad)


@pytest.mark.parametrize("value", ["inf", "nan", "1e12", "0", "-30"])
def test_target_fps_out_of_range_is_refused(tmp_path, capsys, value):
    with pytest.raises(SystemExit) as e:
        _prepare(tmp_path, tmp_path / "d.npz", "--fps", value)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "argument --fps" in err and "from 1 to 1000" in err


@pytest.mark.parametrize("value", ["1e12", "inf", "nan", "0", "0.5"])
def test_labels_fps_out_of_range_is_refused(tmp_path, capsys, clip_text, value):
    src = _folder(tmp_path, {"a.bvh": clip_text}, [f"data/a.bvh,2,walk,walk,{value},344"])
    with pytest.raises(LabelsError, match=rf"labels\.csv, line 2: fps '{value}' is not from 1 to"):
        read_labels(src)
    t = time.perf_counter()
    assert _prepare(src, tmp_path / "d.npz") == 2
    assert time.perf_counter() - t < 30  # no filter of 10^11 taps
    assert f"labels.csv, line 2: fps '{value}'" in capsys.readouterr().err


# byte-order marks


def test_labels_and_bvh_with_a_bom_are_accepted(tmp_path, clip_text):
    src = _folder(tmp_path, {"a.bvh": "\ufeff" + clip_text}, bom=True)
    assert (src / "labels.csv").read_bytes()[:3] == b"\xef\xbb\xbf"
    assert (tmp_path / "data" / "a.bvh").read_bytes()[:3] == b"\xef\xbb\xbf"
    assert _prepare(src, tmp_path / "d.npz") == 0
    with np.load(tmp_path / "d.npz", allow_pickle=False) as d:
        assert list(d["clips"]) == ["a"]


def test_labels_that_are_not_utf8_name_the_file(tmp_path, capsys):
    (tmp_path / "a" / "b").mkdir(parents=True)
    (tmp_path / "a" / "b" / "labels.csv").write_bytes(b"file,subject,action,fps,frames\n\xff\xfe\n")
    assert _prepare(tmp_path / "a" / "b", tmp_path / "d.npz") == 2
    assert "labels.csv: not a UTF-8 text file" in capsys.readouterr().err


# deep and wide hierarchies


def test_a_20000_level_chain_is_refused_at_once():
    text = _chain(20_000)
    t = time.perf_counter()
    with pytest.raises(BvhError, match=rf"deep\.bvh, line \d+: hierarchy deeper than {MAX_DEPTH}"):
        parse_bvh(text, "deep.bvh")
    assert time.perf_counter() - t < 3.0  # was quadratic: 10,000 levels took 3 s


def test_a_chain_within_the_limit_parses():
    bvh = parse_bvh(_chain(MAX_DEPTH - 1), "ok.bvh")
    assert len(bvh.names) == MAX_DEPTH and bvh.parents[-1] == MAX_DEPTH - 2


def _parse_time(text: str) -> float:
    """Best of three, in CPU time of this process (time another process or the hypervisor takes
    from it does not count) with the garbage collector held off (its passes grow with the
    number of live objects, not with the parser's work)."""
    best = float("inf")
    for _ in range(3):
        gc.collect()
        gc.disable()
        try:
            t = time.process_time()
            parse_bvh(text)
            best = min(best, time.process_time() - t)
        finally:
            gc.enable()
    return best


def test_parse_time_is_linear_in_the_joints():
    small, large = _wide(2_500), _wide(20_000)
    assert len(parse_bvh(large).names) == 40_001
    t1, t2 = _parse_time(small), _parse_time(large)
    # 8x the joints: linear parsing takes about 8x as long, quadratic parsing took 64x
    assert t2 < 24 * t1 + 0.05, (t1, t2)


def test_prepare_refuses_a_deep_file_naming_it(tmp_path, capsys):
    src = _folder(tmp_path, {"deep.bvh": _chain(5000)})
    assert _prepare(src, tmp_path / "d.npz") == 2
    assert f"deep.bvh, line 3003: hierarchy deeper than {MAX_DEPTH} levels" in (
        capsys.readouterr().err
    )


def test_more_joints_than_a_humanoid_has_is_refused(tmp_path):
    path = tmp_path / "wide.bvh"
    path.write_text(_wide(MAX_JOINTS))  # and their End Sites: twice as many nodes
    with pytest.raises(BvhError, match=rf"wide\.bvh: {2 * MAX_JOINTS + 1} joints: more than"):
        read_clip(path, 30.0)
