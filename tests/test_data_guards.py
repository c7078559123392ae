"""Non-finite or absurd coordinates never become a data set, and a training run whose loss
turns NaN stops at once and keeps its last good checkpoint."""

import numpy as np
import pytest

from model_runtime.data import authors_npy as an
from model_runtime.data import ntu_skeleton as ns
from model_runtime.data.errors import DataFormatError


@pytest.fixture(scope="module")
def authors_pair(shared_dir, tmp_path_factory):
    """Real CMU walking as the authors' arrays: 3 samples of 40 frames, zero-padded to 60."""
    from model_runtime.data.cmu import clip_to_ntu25

    walk = clip_to_ntu25(shared_dir / "data/cmu_daz_bvh/bvh/07/07_01.bvh.xz", 120.0)
    data = np.zeros((3, 3, 60, 25, 2))
    for k in range(3):
        w = walk[k * 10 : k * 10 + 40].copy()
        w[..., 2] -= 1.2
        data[k, :, :40, :, 0] = ns.world_to_camera(w).transpose(2, 0, 1)
    names = [f"S001C001P{k + 1:03d}R001A001.skeleton" for k in range(3)]
    return data, names


def _from_authors(tmp_path, data, names, capsys):
    from model_runtime.data.__main__ import main

    an.save_authors(tmp_path / "d.npy", tmp_path / "l.pkl", data, names, [0] * len(names))
    out = tmp_path / "set.npz"
    code = main(["from-authors", "--data", str(tmp_path / "d.npy"), "--labels",
                 str(tmp_path / "l.pkl"), "--out", str(out), "--T", "32", "--min-clips", "1",
                 "--no-progress"])  # fmt: skip
    return code, out, capsys.readouterr()


def test_clean_authors_arrays_make_a_finite_data_set(authors_pair, tmp_path, capsys):
    code, out, _ = _from_authors(tmp_path, *authors_pair, capsys)
    assert code == 0
    with np.load(out) as d:
        assert np.isfinite(d["x"]).all() and d["norm_max"] - d["norm_min"] < 10


@pytest.mark.parametrize("value", [np.inf, -np.inf, np.nan, 1e30])
def test_one_bad_coordinate_is_an_error_naming_file_and_sample(
    authors_pair, tmp_path, capsys, value
):
    data, names = authors_pair
    data = data.copy()
    data[1, 2, 17, 3, 0] = value  # sample 1, frame 17, joint 3 (Head), z
    code, out, cap = _from_authors(tmp_path, data, names, capsys)
    assert code == 2 and not out.exists()
    msg = cap.err
    assert str(tmp_path / "d.npy") in msg and "sample 1 (S001C001P002R001A001.skeleton)" in msg
    assert "frame 17, Head, coordinate z" in msg and "Traceback" not in msg


def test_skeleton_folder_with_an_inf(tmp_path, capsys):
    from model_runtime.data.__main__ import main

    rng = np.random.default_rng(0)
    cam = np.tile(rng.uniform(-0.5, 0.5, (1, 25, 3)) + [0, 0, 3.0], (40, 1, 1))
    good = tmp_path / "S001C001P001R001A001.skeleton"
    ns.write_skeleton(good, [[ns.body_from_xyz(f, 7)] for f in cam])
    lines = good.read_text().splitlines()
    fields = lines[4].split()  # the first joint of the first frame: x y z ...
    lines[4] = " ".join(["1e30", *fields[1:]])
    (tmp_path / "S001C001P002R001A001.skeleton").write_text("\n".join(lines) + "\n")
    code = main(["from-ntu", "--source", str(tmp_path), "--out", str(tmp_path / "o.npz"),
                 "--T", "32", "--min-clips", "1", "--no-progress"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and not (tmp_path / "o.npz").exists(), err
    assert "S001C001P002R001A001.skeleton" in err and "beyond" in err


def test_build_refuses_an_absurd_clip(tmp_path):
    from model_runtime.data import dataset
    from model_runtime.data.labels import ClipInfo

    j = np.zeros((40, 25, 3))
    j[..., 2] = np.linspace(0, 1.7, 25)
    j[20, 24, 1] = 5e3
    clip = ClipInfo(clip="c1", path=tmp_path / "c1.bvh", subject=1, action="walk", fps=30.0,
                    frames=40)  # fmt: skip
    opts = dataset.Options(T=16, stride=8, fps=30.0, min_clips=1, split="none")
    with pytest.raises(DataFormatError, match=r"c1\.bvh, clip c1: frame 20, .*beyond"):
        dataset.build([clip], opts, joints={"c1": j}, log=lambda *_: None)


def test_trainer_stops_on_a_non_finite_loss_and_keeps_the_checkpoint(tmp_path):
    pytest.importorskip("torch")
    import torch
    from train_support import opts

    from model_runtime.train import Trainer
    from model_runtime.train.loop import NON_FINITE

    logged = []
    tr = Trainer(opts(tmp_path, steps=4, ckpt_every=2), log=logged.append)
    assert tr.run(progress=False) == "done"
    last = tmp_path / "run" / "last.pt"
    good = last.read_bytes()
    with torch.no_grad():
        next(tr.D.parameters()).fill_(float("nan"))
    assert tr.run(steps=12, progress=False) == NON_FINITE
    assert tr.step == 5  # the first step after the damage
    assert last.read_bytes() == good
    assert any("non-finite d_loss = nan" in m and "keeps the last good" in m for m in logged)
    again = Trainer(opts(tmp_path, steps=4), resume=True, log=lambda *_: None)
    assert again.step == 4 and all(torch.isfinite(p).all() for p in again.D.parameters())
