"""The ST-GCN feature classifier and the evaluation command (torch)."""

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")


def test_classifier_learns_separable_classes_and_round_trips(tmp_path):
    from train_support import tiny_dataset

    from model_runtime.train.metrics.classifier import (
        load_classifier,
        save_classifier,
        train_classifier,
    )

    d = np.load(tiny_dataset(tmp_path / "tiny.npz", n=64))
    tr = d["split"] == "train"
    clf = train_classifier(d["x"][tr], d["y"][tr], 2, epochs=20, batch=16, log=None)
    feats, logits = clf.embed(d["x"][~tr])
    assert feats.shape == (int((~tr).sum()), 64)
    assert (logits.argmax(1) == d["y"][~tr]).mean() >= 0.9
    save_classifier(clf, tmp_path / "clf.pt", {"data": "tiny"})
    clf2, meta = load_classifier(tmp_path / "clf.pt")
    assert meta["data"] == "tiny" and meta["n_classes"] == 2
    assert np.allclose(clf2.embed(d["x"][~tr])[0], feats, atol=1e-6)


def test_evaluate_command_rows_and_json(tmp_path):
    from train_support import opts

    from model_runtime.train import Trainer
    from model_runtime.train.evaluate import load_npz, main
    from model_runtime.train.export import export_generator
    from model_runtime.train.pictures import read_png_size

    o = opts(tmp_path, steps=4)
    Trainer(o, log=lambda *_: None).run(progress=False)
    model = export_generator(Path(o.out) / "last.pt", tmp_path / "m.safetensors")
    ob = opts(tmp_path, steps=4, arch="cgan", out=str(tmp_path / "cgan"))
    Trainer(ob, log=lambda *_: None).run(progress=False)
    out = tmp_path / "eval.json"
    args = ["--data", o.data, "--split", "test", "--model", str(model), "--name", "kinetic",
            "--model", str(Path(ob.out) / "last.pt"), "--name", "cgan",
            "--classifier", str(tmp_path / "clf.pt"), "--classifier-epochs", "2",
            "--out", str(out), "--threads", "1", "--timing-sheet", str(tmp_path / "t.png")]  # fmt: skip
    assert main(args) == 0
    w, h = read_png_size(tmp_path / "t.png")  # a cell per class, two a row
    assert w > 800 and h > 100 * ((len(load_npz(o.data)["class_names"]) + 1) // 2)
    res = json.loads(out.read_text())
    names = [r["name"] for r in res["rows"]]
    assert names == ["real train vs test (floor)", "kinetic", "cgan"]
    floor, kin, cg = res["rows"]
    assert floor["n"] == kin["n"] == cg["n"] == sum(res["compared_per_class"].values())
    # an untrained generator is far from the data; the real train windows are close
    assert kin["mmd_s"] > floor["mmd_s"] and kin["fid"] > floor["fid"]
    # the floor's recognition is the classifier's on the held-out windows, per class too
    assert floor["accuracy"] == pytest.approx(res["classifier"]["accuracy_real"])
    per_class = [v for k, v in floor.items() if k.startswith("accuracy/")]
    assert len(per_class) == len(np.unique(load_npz(o.data)["y"]))
    assert floor["accuracy_worst"] == min(per_class) <= floor["accuracy"] <= max(per_class)
    assert "| kinetic |" in res["table_markdown"]
    assert (tmp_path / "clf.pt").exists()


def test_classifier_uses_the_skeleton_partitions():
    from model_runtime.graph import Graph
    from model_runtime.train.metrics.classifier import ActionClassifier

    clf = ActionClassifier(3)
    a = Graph("ntu25").levels[0].A
    assert np.array_equal(clf.a.numpy(), a.astype(np.float32)) and a.shape == (3, 25, 25)
    # a pose change at one hand reaches the other hand only through the graph, block by block
    x = torch.zeros(1, 3, 16, 25)
    clf.eval()
    blk = clf.blocks[0]
    h0 = blk(x, clf.a).detach()
    x[0, :, :, 7] = 1.0  # HandLeft
    h1 = blk(x, clf.a).detach()
    changed = (h1 - h0).abs().sum(dim=(0, 1, 2)) > 0
    assert changed[7] and changed[6] and not changed[11]  # HandLeft, WristLeft, HandRight


def test_cached_classifier_is_reused_only_for_the_same_train_split(tmp_path):
    from train_support import tiny_dataset

    from model_runtime.train.evaluate import get_classifier, load_npz

    data = load_npz(tiny_dataset(tmp_path / "tiny.npz", n=32))
    data["path"] = str(tmp_path / "tiny.npz")
    path = tmp_path / "clf.pt"
    logs = []
    get_classifier(path, data, epochs=1, log=logs.append)
    first = path.read_bytes()
    logs.clear()
    get_classifier(path, data, epochs=1, log=logs.append)
    assert path.read_bytes() == first and not any("retraining" in m for m in logs)
    data["x"] = data["x"].copy()
    data["x"][np.flatnonzero(data["split"] == "train")[0]] += 0.01
    logs.clear()
    get_classifier(path, data, epochs=1, log=logs.append)
    assert any("trained on other data" in m for m in logs) and path.read_bytes() != first


def test_default_files_are_where_the_repository_keeps_them():
    """The evaluation classifier's default file and the inference bench's fixture are found
    from the modules' own place: models/ of this repository, ../shared beside it."""
    from model_runtime.train import evaluate, inference_bench

    repo = Path(__file__).resolve().parents[1]
    assert evaluate.DEFAULT_CLASSIFIER == repo / "models" / "cmu_eval_classifier.pt"
    assert evaluate.DEFAULT_CLASSIFIER.is_file()
    assert inference_bench.FIXTURE.is_relative_to(repo.parent / "shared" / "fixtures")
