"""Evaluate generators against the real data: a metrics table (markdown) and a json file.

``python -m model_runtime.train.evaluate --model models/cmu_default.safetensors --data data/cmu_ntu25.npz --split test``

Rows:
- ``real train vs test``: the floor; the real train windows compared with the held-out test
  windows exactly as a generator's clips are (its accuracy column is the classifier's accuracy
  on the real test windows, the reference for the generated rows);
- one row per ``--model``: our ``.safetensors`` (through ``load_generator``), or a training
  checkpoint ``last.pt`` of Kinetic-GAN or of the c-GAN baseline (torch).

Every row is compared with the same reference set (the ``--split`` windows) with the same MMD
bandwidths and the same classifier. The compared set has, per class, as many clips as the real
train split has windows of that class (at most ``--max-per-class``), so the floor and the
generated rows use equal set sizes. Generated clips use fixed seeds (reproducible).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from ..normalisation import to_metres, to_normalised
from .metrics import EvalContext, calc_metrics, list_metrics
from .metrics.mmd import bandwidths

DEFAULT_CLASSIFIER = Path(__file__).resolve().parents[2] / "models" / "cmu_eval_classifier.pt"

COLUMNS = [
    ("mmd_a", "MMD_a", "{:.4f}"),
    ("mmd_s", "MMD_s", "{:.4f}"),
    ("mmd_a_authors", "MMD_a (authors' script)", "{:.4f}"),
    ("mmd_s_authors", "MMD_s (authors' script)", "{:.4f}"),
    ("fid", "FID", "{:.2f}"),
    ("accuracy", "Accuracy", "{:.3f}"),
    ("accuracy_worst", "Accuracy (worst class)", "{:.3f}"),
    ("diversity", "Diversity", "{:.2f}"),
    ("multimodality", "Multimodality", "{:.2f}"),
    ("bone_cv_pct", "Bone-length CV %", "{:.2f}"),
    ("foot_skate", "Foot skate m/s", "{:.3f}"),
    ("skate_ratio", "Skate / real", "{:.2f}"),
    ("accel", "Accel m/s²", "{:.2f}"),
    ("accel_ratio", "Accel / real", "{:.2f}"),
    ("hip_width", "Hip width m", "{:.3f}"),
    ("hip_width_err_pct", "Hip err %", "{:.1f}"),
    ("broken_pct", "Broken %", "{:.1f}"),
    ("sunk_pct", "Sunk %", "{:.1f}"),
    ("penetration", "Penetration m", "{:.4f}"),
    ("root_speed_ratio_worst", "Root speed / real (worst class)", "{:.2f}"),
    ("profile_dev", "Profile dev.", "{:.3f}"),
    ("timing_lock", "Timing lock", "{:.3f}"),
    ("spread_lock", "Spread lock", "{:.3f}"),
    ("turn_deg", "Net turn (deg, median)", "{:.1f}"),
    ("turn_ratio_worst", "Turn / real (worst class)", "{:.2f}"),
    ("pelvis_range", "Pelvis range m (median)", "{:.3f}"),
    ("pelvis_range_ratio_worst", "Pelvis range / real (worst class)", "{:.2f}"),
    ("wrist_speed_ratio_worst", "Wrist speed / real (worst class)", "{:.2f}"),
    ("ankle_speed_ratio_worst", "Ankle speed / real (worst class)", "{:.2f}"),
]


def load_npz(path: str | Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    d["class_names"] = [str(c) for c in d["class_names"]]
    d["split"] = d["split"].astype(str)
    d["fps"] = float(np.asarray(d.get("fps", 30.0)).reshape(-1)[0])
    return d


def per_class_counts(y: np.ndarray, n_classes: int, cap: int) -> np.ndarray:
    return np.minimum(np.bincount(y, minlength=n_classes), cap)


def subsample_per_class(y: np.ndarray, counts: np.ndarray, seed: int = 0) -> np.ndarray:
    """Indices: ``counts[c]`` windows of each class c, drawn without replacement."""
    rng = np.random.default_rng(seed)
    idx = [rng.choice(np.flatnonzero(y == c), k, replace=False) for c, k in enumerate(counts) if k]
    return np.sort(np.concatenate(idx))


def generate_clips(model: str, labels: np.ndarray, psi: float = 1.0, backend: str = "auto",
                   batch: int = 256, seed: int = 0, raw: bool = False,
                   norm=None) -> tuple[np.ndarray, str]:  # fmt: skip
    """Clips ``(N, C, T, V)`` for ``labels`` from a model file; sample i uses seed ``seed + i``.

    A bone-output model's clips are its joints (``to_joints``: FK, planted feet) put in the data
    set's normalised space ``norm = (norm_min, norm_max)``, so they compare with real windows."""
    p = Path(model)
    if p.suffix in (".pt", ".pth") and _is_train_file(p):
        kind = "raw G" if raw else "EMA G where kept"
        out, cfg = _generate_from_run(p, labels, psi, seed, batch, raw)
        how = f"run checkpoint, {kind} (torch)"
    else:
        from .. import load_generator

        g = load_generator(model, backend=backend)
        out = np.concatenate([
            g.generate(
                labels[i : i + batch], seeds=seed + np.arange(i, min(i + batch, len(labels))), psi=psi
            )
            for i in range(0, len(labels), batch)
        ])  # fmt: skip
        cfg, how = g.config, f"load_generator ({backend})"
    if getattr(cfg, "output", "joints") == "bones":
        if norm is None:
            raise ValueError(f"{model}: a bone-output model's clips need the data's norm_min/max")
        from ..motion_head import to_joints

        out = to_normalised(to_joints(out, cfg), *norm)
    return out, how


def _is_train_file(p: Path) -> bool:
    try:
        from .state import load_carry_forward

        load_carry_forward(p)
        return True
    except Exception:
        return False


def _generate_from_run(
    p: Path, labels: np.ndarray, psi: float, seed: int, batch: int, raw: bool = False
) -> tuple[np.ndarray, object]:
    import torch

    from .state import load_carry_forward

    st = load_carry_forward(p)
    if st["arch"] == "cgan":
        from .baselines import CGANConfig, CGANGenerator

        g = CGANGenerator(CGANConfig.from_dict(json.loads(st["model_config_json"])))
        g.load_state_dict(st["G"] if raw else st.get("G_ema", st["G"]))
        g.eval()
        kw, cfg = {}, None
    else:
        from .export import generator_from_run

        g, _, _ = generator_from_run(p, raw=raw)
        cfg = g.cfg
        if psi != 1.0:
            g.compute_class_w_mean(1000, seed=0)
        kw = {"psi": psi}
    gen = torch.Generator().manual_seed(seed)
    mirror = None
    if getattr(cfg, "mirror_draws", False):  # as the exported model will (.symmetry)
        from .mirror import Mirror

        mirror = Mirror(cfg)
    outs = []
    with torch.no_grad():
        for i in range(0, len(labels), batch):
            lab = torch.from_numpy(labels[i : i + batch].astype(np.int64))
            z = torch.randn(
                len(lab),
                g.latent_dim if hasattr(g, "latent_dim") else g.cfg.latent_dim,
                generator=gen,
            )
            out = g(z, lab, **kw)
            if mirror is not None:
                out = mirror(out, torch.rand(len(lab), generator=gen) < 0.5)
            outs.append(out.numpy())
    return np.concatenate(outs), cfg


def train_fingerprint(data: dict) -> str:
    """sha256 of the real train windows, labels and class names a classifier is trained on."""
    tr = data["split"] == "train"
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(data["x"][tr], dtype=np.float32).tobytes())
    h.update(np.ascontiguousarray(data["y"][tr], dtype=np.int64).tobytes())
    h.update("\n".join(map(str, data["class_names"])).encode())
    return h.hexdigest()


def get_classifier(path: Path, data: dict, epochs: int, log=print):
    """The evaluation classifier cached at ``path`` when it was trained on exactly this data
    set's train split (same fingerprint); otherwise train one and replace the cache."""
    from .metrics.classifier import (
        classifier_meta,
        load_classifier,
        save_classifier,
        train_classifier,
    )

    fp = train_fingerprint(data)
    if path.exists():
        cached = classifier_meta(path)
        if cached.get("data_sha256") == fp:
            model, meta = load_classifier(path)
            log(f"classifier: {path} (trained on {meta.get('data', '?')})")
            return model, meta
        log(f"classifier: {path} was trained on other data ({cached.get('data', '?')}); retraining")
    tr = data["split"] == "train"
    t0 = time.time()
    model = train_classifier(
        data["x"][tr], data["y"][tr], len(data["class_names"]), epochs=epochs, log=log
    )
    meta = {
        "data": Path(data["path"]).name,
        "data_sha256": fp,
        "epochs": epochs,
        "train_seconds": time.time() - t0,
    }
    save_classifier(model, path, meta)
    log(f"classifier: trained in {meta['train_seconds']:.0f}s, saved to {path}")
    return model, {**model.meta, **meta}


def comparison_sheet(data: dict, model: str, out: str | Path, per_class: int = 2, frames: int = 6,
                     split: str = "test", seed: int = 1000) -> np.ndarray:  # fmt: skip
    """PNG: per class, ``per_class`` rows of [a real ``split`` window | a generated clip], each
    as ``frames`` stick figures (the data preview's view and colours: left limbs orange, right
    blue)."""
    from ..data.preview import BG, CELL_H, CELL_W, FLOOR, LABEL_H, TEXT, draw_figure
    from ..data.windows import facing_angle, rotate_z
    from .pictures import draw_text, write_png

    k = len(data["class_names"])
    labels = np.repeat(np.arange(k), per_class)
    gen, _ = generate_clips(model, labels, seed=seed, norm=(data["norm_min"], data["norm_max"]))
    T = data["x"].shape[2]
    ts = np.unique(np.linspace(0, T - 1, frames).round().astype(int))
    row_h, gap = CELL_H + LABEL_H, 24
    img = np.empty((row_h * len(labels), CELL_W * len(ts) * 2 + gap, 3), np.uint8)
    img[:] = BG
    sel = np.flatnonzero(data["split"] == split)
    for r, c in enumerate(labels):
        pool = sel[data["y"][sel] == c]
        i = int(pool[np.linspace(0, len(pool) - 1, per_class).round().astype(int)[r % per_class]])
        top = r * row_h
        floor_row = top + row_h - 6
        img[floor_row, :] = FLOOR
        name = data["class_names"][c]
        draw_text(img, 3, top + 3, f"{name}: real {data['clip'][i]}", TEXT)
        draw_text(img, CELL_W * len(ts) + gap + 3, top + 3, f"{name}: generated", TEXT)
        for half, clip in enumerate((data["x"][i], gen[r])):
            w = to_metres(clip, data["norm_min"], data["norm_max"])  # (T, V, 3)
            view = rotate_z(w, -facing_angle(w[0]) - np.pi / 2 + np.radians(30.0))
            x0 = half * (CELL_W * len(ts) + gap)
            for col, t in enumerate(ts):
                frame = view[t].copy()
                frame[:, 0] -= frame[0, 0]
                draw_figure(img, frame, (x0 + col * CELL_W + CELL_W / 2, floor_row))
    write_png(out, img)
    return img


def timing_sheet(data: dict, model: str, out: str | Path, per_class: int = 100,
                 split: str = "test", psi: float = 1.0, seed: int = 0) -> np.ndarray:  # fmt: skip
    """PNG (:mod:`.timing_sheet`): the timing lock of ``model`` against ``data``'s ``split``
    windows (``load_npz``): ``per_class`` generated draws of each class (seeds ``seed`` …) and
    as many of its real windows at most, spread over the split."""
    from .pictures import write_png
    from .timing_sheet import timing_image

    names = list(data["class_names"])
    lo, hi = data["norm_min"], data["norm_max"]
    labels = np.repeat(np.arange(len(names)), per_class)
    gen, _ = generate_clips(model, labels, psi=psi, seed=seed, norm=(lo, hi))
    sel = np.flatnonzero(data["split"] == split)
    real, fake = [], []
    for c in range(len(names)):
        pool = sel[data["y"][sel] == c]
        if len(pool) < 2:
            raise ValueError(f"{split} split: class {names[c]!r} has {len(pool)} windows, need 2")
        pick = pool[np.linspace(0, len(pool) - 1, min(per_class, len(pool))).round().astype(int)]
        real.append(to_metres(data["x"][np.unique(pick)], lo, hi))
        fake.append(to_metres(gen[labels == c], lo, hi))
    img = timing_image(real, fake, names)
    write_png(out, img)
    return img


def markdown_table(rows: list[dict]) -> str:
    head = "| model | " + " | ".join(c[1] for c in COLUMNS) + " |"
    sep = "|---|" + "---|" * len(COLUMNS)
    lines = [head, sep]
    for r in rows:
        cells = [fmt.format(r[k]) if isinstance(r.get(k), float) else "–" for k, _, fmt in COLUMNS]
        lines.append(f"| {r['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def evaluate(args) -> dict:
    import torch

    torch.set_num_threads(max(1, args.threads))
    data = load_npz(args.data)
    data["path"] = args.data
    k = len(data["class_names"])
    ref_sel = data["split"] == args.split
    tr_sel = data["split"] == "train"
    ref, ref_y = data["x"][ref_sel], data["y"][ref_sel]
    counts = per_class_counts(data["y"][tr_sel], k, args.max_per_class)
    clf, clf_meta = get_classifier(Path(args.classifier), data, args.classifier_epochs)

    def embed(x):
        return clf.embed(x)

    bw = bandwidths(ref)
    common = dict(
        ref=ref, ref_y=ref_y, norm_min=data["norm_min"], norm_max=data["norm_max"],
        fps=data["fps"], embed=embed, bandwidths=bw,
    )  # fmt: skip
    # the floor's recognition, over all and per class: the classifier's on the held-out windows
    ref_acc = calc_metrics(["accuracy"], EvalContext(clips=ref, clips_y=ref_y, **common))
    clf_acc = ref_acc["accuracy"]
    print(f"classifier accuracy on real {args.split} windows: {clf_acc:.3f}")
    names = args.metrics or list_metrics()
    rows = []
    # the floor: real train windows vs the reference
    tri = np.flatnonzero(tr_sel)[subsample_per_class(data["y"][tr_sel], counts)]
    ctx = EvalContext(clips=data["x"][tri], clips_y=data["y"][tri], **common)
    res = {**calc_metrics(names, ctx), **ref_acc}
    rows.append({"name": f"real train vs {args.split} (floor)", "n": int(len(tri)), **res})
    labels = np.repeat(np.arange(k), counts)
    for m, name in zip(args.model, args.name or [None] * len(args.model)):
        t0 = time.time()
        clips, how = generate_clips(m, labels, psi=args.psi, backend=args.backend, raw=args.raw,
                                    norm=(data["norm_min"], data["norm_max"]))  # fmt: skip
        gen_s = time.time() - t0
        ctx = EvalContext(clips=clips, clips_y=labels, **common)
        res = calc_metrics(names, ctx)
        rows.append({"name": name or Path(m).name, "path": str(m), "loaded_with": how,
                     "n": int(len(labels)), "generate_seconds": gen_s, **res})  # fmt: skip
    return {
        "data": str(args.data),
        "split": args.split,
        "reference_windows": int(len(ref)),
        "reference_per_class": {
            c: int((ref_y == i).sum()) for i, c in enumerate(data["class_names"])
        },
        "compared_per_class": {c: int(n) for c, n in zip(data["class_names"], counts)},
        "class_names": data["class_names"],
        "classifier": {"path": str(args.classifier), "accuracy_real": clf_acc, **clf_meta},
        "bandwidths": bw,
        "psi": args.psi,
        "rows": rows,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m model_runtime.train.evaluate", description=__doc__.split("\n")[0]
    )
    p.add_argument("--model", action="append", default=[], help="model file (repeatable)")
    p.add_argument("--name", action="append", help="row name for each --model (repeatable)")
    p.add_argument("--data", required=True, help="npz data set")
    p.add_argument("--split", default="test", help="reference split (default test)")
    p.add_argument("--out", default="", help="json output (default runs/eval/<data>_<split>.json)")
    p.add_argument(
        "--classifier",
        default=str(DEFAULT_CLASSIFIER),
        help="classifier file; trained and saved there if missing",
    )
    p.add_argument("--classifier-epochs", type=int, default=12)
    p.add_argument("--max-per-class", type=int, default=300, help="cap of compared clips per class")
    p.add_argument("--psi", type=float, default=1.0, help="truncation for generated clips")
    p.add_argument("--backend", default="auto", help="backend for .safetensors models")
    p.add_argument("--metrics", nargs="*", help=f"subset of {list_metrics()}")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--raw", action="store_true", help="run checkpoints: use the raw G, not EMA")
    p.add_argument(
        "--sheet", default="", help="also write a real-vs-generated PNG of the first --model"
    )
    p.add_argument(
        "--timing-sheet",
        default="",
        help="also write a PNG of the first --model's timing lock against the split's windows",
    )
    args = p.parse_args(argv)
    if args.sheet and args.model:
        comparison_sheet(load_npz(args.data), args.model[0], args.sheet, split=args.split)
        print(f"wrote {args.sheet}")
    if args.timing_sheet and args.model:
        timing_sheet(load_npz(args.data), args.model[0], args.timing_sheet,
                     per_class=args.max_per_class, split=args.split, psi=args.psi)  # fmt: skip
        print(f"wrote {args.timing_sheet}")
    res = evaluate(args)
    table = markdown_table(res["rows"])
    print(table)
    out = Path(args.out or f"runs/eval/{Path(args.data).stem}_{args.split}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    res["table_markdown"] = table
    out.write_text(json.dumps(res, indent=2, default=float), encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
