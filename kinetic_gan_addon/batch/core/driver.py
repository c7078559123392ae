"""The local batch driver: validate, plan, skip finished clips, render the rest, finish the set.

Order of work, so that a bad spec writes nothing and a killed run loses at most one clip:

1. parse and validate the spec, load the model, check the classes and the clip length, build
   the scene (a user character's file and armature are checked here) — nothing written yet;
2. create the output folder, delete temporary files of dead runs, read the manifest and keep
   clips whose files still match their row;
3. render each remaining clip of this shard (the adapter's ``worker.render_clip``) and append its row;
4. when the whole plan is done, rewrite the manifest in plan order and write the data-set files
   (PYSKL annotations, contact sheet).

SIGINT / SIGTERM set a flag; the run stops after the clip in progress (a second signal stops as
soon as the current render call returns, discarding that clip). The manifest is written only here, never by a worker.
"""

import dataclasses
import json
import re
import signal
import sys
import time
from pathlib import Path

import numpy as np

from . import files, limits, manifest, motion, png, pyskl
from .plan import PlanItem, build_plan, estimate_seconds, parse_shard, plan_items, shard
from .progress import Progress
from .spec import Spec, SpecError, check_classes, nested_record, parse_spec

SPEC_RECORD = "spec.json"
CONTACT_SHEET = "contact_sheet.png"
# Written first into a new or empty --out folder: the folder is a data set of this renderer, so
# a later run may resume there and delete its own temporary files. A folder without it that is
# not empty is refused.
MARKER = ".kinetic-gan-dataset"
MARKER_TEXT = "kinetic-gan-blender batch data set: docs/BATCH.md\n"
# The only names this renderer writes at the top of --out and in --out/clips.
TOP_NAMES = frozenset(
    {MARKER, SPEC_RECORD, manifest.NAME, CONTACT_SHEET, pyskl.FILE_2D, pyskl.FILE_3D}
)
CLIPS = "clips"
CLIP_NAME = re.compile(r"^S[0-9]{3,}P[0-9]{3,}R[0-9]{3,}A[0-9]{3,}$")


class OutDirError(SpecError):
    """An --out folder this renderer must not write into (exit 2, nothing written)."""


class Stop:
    """SIGINT/SIGTERM handling: the first signal asks to stop after the current clip."""

    def __init__(self, stream):
        self.requested = None
        self.stream = stream
        self._old = {}

    def _handle(self, signum, frame):
        if self.requested is not None:
            raise KeyboardInterrupt
        self.requested = signal.Signals(signum).name
        print(
            f"\n{self.requested}: stopping after the clip in progress", file=self.stream, flush=True
        )

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)


@dataclasses.dataclass
class Prepared:
    spec: Spec
    info: motion.ModelInfo
    plan: list[PlanItem]
    mine: list[PlanItem]
    n_plan: int = -1  # clips in the plan and in this shard (for a dry run, whose lists are
    n_mine: int = -1  # only the first DRY_RUN_SHOWN clips of the shard)

    def __post_init__(self):
        self.n_plan = len(self.plan) if self.n_plan < 0 else self.n_plan
        self.n_mine = len(self.mine) if self.n_mine < 0 else self.n_mine


DRY_RUN_SHOWN = 50


def prepare(spec_path: str | Path, shard_text: str | None = None, full: bool = True) -> Prepared:
    """Steps that write nothing: spec and its values, model, classes, length and plan.

    :param full: build every clip of the plan; False (``--dry-run``) builds only the first
        :data:`DRY_RUN_SHOWN` clips of the shard, so a plan of any size is described at once.
    """
    try:
        spec = parse_spec(spec_path)
    except UnicodeDecodeError as exc:
        raise SpecError(
            f"{spec_path}: the spec is not UTF-8 text (byte {exc.start}: {exc.reason})"
        ) from None
    limits.check_spec(spec)
    _, info = motion.load(spec)
    class_ids = check_classes(spec, info.class_names)
    limits.check_plan_size(spec, len(class_ids))
    motion.check_length(spec, info)
    i, n = parse_shard(shard_text) if shard_text is not None else (1, 1)
    if not full:
        total = len(class_ids) * spec.motion.clips_per_class
        indices = range(i - 1, total, n)
        shown = plan_items(spec, info.class_names, class_ids, indices[:DRY_RUN_SHOWN])
        return Prepared(spec, info, [], shown, n_plan=total, n_mine=len(indices))
    plan = build_plan(spec, info.class_names, class_ids)
    mine = plan if shard_text is None else shard(plan, i, n)
    return Prepared(spec, info, plan, mine)


def describe(p: Prepared, stream=sys.stdout) -> None:
    """The ``--dry-run`` report: clips, cameras, frames and an estimate of the time."""
    spec = p.spec
    m, w, h = spec.motion, *spec.render.resolution
    n_frames = p.n_mine * m.frames * len(spec.cameras)
    print(f"spec      {spec.path}", file=stream)
    print(f"model     {spec.model.path} (classes: {', '.join(p.info.class_names)})", file=stream)
    print(
        f"clips     {p.n_mine} of {p.n_plan} ({m.clips_per_class} per class), "
        f"{len(spec.cameras)} cameras, {m.frames} frames at {m.fps:g} fps, {w}x{h}, {spec.render.engine}",
        file=stream,
    )
    for item in p.mine:
        cams = " ".join(f"C{c.index:03d}@{c.azimuth:+.1f}°" for c in item.cameras)
        print(
            f"  {item.name}  {item.class_name:<16} seed {item.seed:<6} psi {item.psi:.3f}  {cams}",
            file=stream,
        )
    if p.n_mine > len(p.mine):
        print(f"  … and {p.n_mine - len(p.mine)} more", file=stream)
    print(f"frames    {n_frames} to render", file=stream)
    print(f"estimate  ~{estimate_seconds(spec, p.n_mine):.0f} s", file=stream)


def preview_names(plan: list[PlanItem], count: int) -> set[str]:
    """The clips shown on the contact sheet: ``count`` spread evenly over the plan."""
    if not plan or count <= 0:
        return set()
    idx = np.unique(np.round(np.linspace(0, len(plan) - 1, min(count, len(plan)))).astype(int))
    return {plan[i].name for i in idx}


def _spec_record(spec: Spec) -> dict:
    """The resolved spec, a table per TOML table (``{"motion": {"seed": 0, …}, …}``), plus the
    model file's SHA-256 (a retrained "default" is another spec)."""
    d = dataclasses.asdict(spec)
    d.pop("path")
    d["model_sha256"] = files.sha256(motion.model_file(spec))
    return json.loads(json.dumps(d))


def _with_new_fields(have):
    """A record of an older version, with the fields added since at their defaults: a field that
    did not exist then behaved as its default does now (``outputs.masks`` false, no
    occluders), so the same spec is still the same data set."""
    if not isinstance(have, dict):
        return have
    defaults = json.loads(json.dumps(dataclasses.asdict(Spec(path=""))))

    def fill(rec: dict, base: dict) -> dict:
        out = dict(rec)
        for k, v in base.items():
            if k not in out:
                out[k] = v
            elif isinstance(out[k], dict) and isinstance(v, dict):
                out[k] = fill(out[k], v)
        return out

    defaults.pop("path")
    defaults.pop("cameras")  # a list: an older record always had it
    return fill(have, defaults)


def _differences(have, want: dict, prefix: str = "") -> list[str]:
    """The fields in which a record differs from ``want``, by dotted name (``motion.seed``)."""
    if not isinstance(have, dict):
        return [prefix + k for k in sorted(want)]
    out = []
    for k in sorted(set(have) | set(want)):
        a, b = have.get(k), want.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(prefix + k)
    return out


def _legacy_record(out: Path) -> bool:
    """A folder made before the marker existed: its ``spec.json`` is a spec record of ours."""
    try:
        have = json.loads((out / SPEC_RECORD).read_bytes())
    except (OSError, ValueError):
        return False
    return isinstance(have, dict) and isinstance(have.get("model_sha256"), str)


def _claim_out_dir(out: Path) -> None:
    """Refuse a path that is a file, or a folder that is not empty and holds no data set of this
    renderer; otherwise make sure the folder exists and carries the marker."""
    if out.exists() and not out.is_dir():
        raise OutDirError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and not (out / MARKER).is_file():
        try:
            entries = sorted(x.name for x in out.iterdir())
        except OSError as exc:
            raise OutDirError(
                f"--out {out}: cannot list the folder: {exc.strerror or exc}"
            ) from exc
        # another shard claiming the same new folder: its marker is still under a temporary name
        entries = [e for e in entries if (files.temp_target(e) or ("",))[0] != MARKER]
        # ... or its marker landed after the first look: a shard writes the marker before any
        # other file, so a marker found now covers everything the listing saw
        if entries and not (out / MARKER).is_file() and not _legacy_record(out):
            shown = ", ".join(entries[:5]) + (", …" if len(entries) > 5 else "")
            raise OutDirError(
                f"--out {out}: the folder is not empty ({shown}) and is not a data set of this "
                f"renderer (no {MARKER}); nothing was written: use a new or empty folder"
            )
    try:
        out.mkdir(parents=True, exist_ok=True)
        if not (out / MARKER).is_file():
            files.write_bytes(out / MARKER, MARKER_TEXT.encode("utf-8"))
    except OSError as exc:
        raise OutDirError(f"--out {out}: cannot write there: {exc.strerror or exc}") from exc


def _check_out_dir(out: Path, spec: Spec) -> None:
    """Claim ``out`` (:func:`_claim_out_dir`) and check or write its spec record. A record of
    another spec (or model) is refused once any clip of it is finished; a folder with no
    finished clip takes the new spec."""
    _claim_out_dir(out)
    record = out / SPEC_RECORD
    want = _spec_record(spec)
    if record.is_file():
        try:
            have = json.loads(record.read_bytes())
        except ValueError:
            have = None
        if have != want:
            # a flat record of an older version: the same spec is the same data set (and
            # the record is rewritten in today's shape)
            have = _with_new_fields(nested_record(have))
            if have != want and manifest.read(out):
                if have is None:
                    raise OutDirError(
                        f"{record}: not a spec record (not JSON) in a folder with finished "
                        "clips; use a new --out folder"
                    )
                raise OutDirError(
                    f"{out} holds a data set made from a different spec (differs in: "
                    f"{', '.join(_differences(have, want))}); use a new --out folder"
                )
            files.write_json(record, want)
    else:
        files.write_json(record, want)


def _row(item: PlanItem, entries: list[dict]) -> dict:
    return {
        **item.identity(),
        "frames": item.frames,
        "frames_per_class": {
            str(c): int(n) for c, n in zip(*np.unique(item.frame_classes(), return_counts=True))
        },
        "samples": [item.video_name(c) for c in item.cameras],
        "files": entries,
    }


def open_out_dir(out: Path, p: Prepared, stream) -> tuple[list[PlanItem], int, list[str]]:
    """Open ``out`` for a run of ``p`` (local or distributed): refuse a folder of another spec,
    delete the temporary files of dead runs, and return the clips still to render (a clip whose
    manifest row and files are valid is done), how many are done, and the preview clips."""
    _check_out_dir(out, p.spec)
    stale = files.remove_stale(out, TOP_NAMES.__contains__)
    stale += files.remove_stale(out / CLIPS, lambda n: bool(CLIP_NAME.match(n)))
    for path in stale:
        print(f"removed unfinished {path.relative_to(out)}", file=stream)
    rows = manifest.read(out)
    todo = [
        it for it in p.mine if not (it.name in rows and manifest.row_is_valid(out, rows[it.name]))
    ]
    outputs = p.spec.outputs
    previews = preview_names(p.plan, outputs.contact_sheet_clips if outputs.contact_sheet else 0)
    return todo, len(p.mine) - len(todo), previews


def finish(out: Path, p: Prepared) -> list[Path]:
    """Data-set files, once every clip of the plan has its row. Returns what was written."""
    names = [item.name for item in p.plan]
    if not manifest.finalize(out, names):
        return []
    written = [manifest.path_of(out)]
    if p.spec.outputs.pyskl:
        written += pyskl.write(out, names, p.spec.dataset.val_fraction)
    if p.spec.outputs.contact_sheet:
        tiles = [
            png.read(out / "clips" / n / "preview.png")
            for n in names
            if (out / "clips" / n / "preview.png").is_file()
        ]
        if tiles:
            written.append(png.write(out / CONTACT_SHEET, png.contact_sheet(tiles)))
    return written


def render(spec_path, out, shard_text=None, stream=sys.stderr, *, clips) -> dict:
    """Render (the shard of) a spec into ``out``; returns the summary.

    :param clips: what renders a clip in this process: the Blender adapter's
        :mod:`..blender.worker` (``worker_for(spec)``, ``render_clip(item, out, spec, preview)``),
        given by the command line; the core does not import it."""
    t0 = time.perf_counter()
    p = prepare(spec_path, shard_text)
    engine_worker = clips.worker_for(p.spec)  # builds the scene: checks the character file
    out = Path(out)
    todo, skipped, previews = open_out_dir(out, p, stream)
    frames_per_clip = p.spec.motion.frames * len(p.spec.cameras)
    progress = Progress(len(todo), frames_per_clip, stream)
    if skipped:
        print(f"{skipped} clip(s) already finished, skipped", file=stream)
    done = 0
    setup_s = time.perf_counter() - t0
    render_start = engine_worker.render_seconds
    t_loop = time.perf_counter()
    stopped = None
    with Stop(stream) as stop:
        for item in todo:
            if stop.requested:
                break
            entries = clips.render_clip(item, out, p.spec, preview=item.name in previews)
            manifest.append(out, _row(item, entries))
            done += 1
            progress.update(done, item.name)
        stopped = stop.requested
    loop_s = time.perf_counter() - t_loop
    progress.close()
    written = [] if stopped else finish(out, p)
    summary = run_summary(
        p, out, done, skipped, frames_per_clip, setup_s, loop_s,
        engine_worker.render_seconds - render_start, t0, engine_worker.engine, stopped, written,
    )  # fmt: skip
    _print_summary(summary, out, written, stream)
    return summary


def run_summary(p: Prepared, out: Path, done: int, skipped: int, frames_per_clip: int,
                setup_s: float, loop_s: float, engine_s: float, t0: float, engine: str,
                stopped, written: list[Path]) -> dict:  # fmt: skip
    """The figures every engine's run reports (local and distributed alike)."""
    return {
        "clips_rendered": done,
        "clips_skipped": skipped,
        "clips_in_plan": len(p.plan),
        "frames_rendered": done * frames_per_clip,
        "setup_s": round(setup_s, 3),
        "render_loop_s": round(loop_s, 3),
        "engine_s": round(engine_s, 3),
        "wall_s": round(time.perf_counter() - t0, 3),
        "frames_per_s": round(done * frames_per_clip / loop_s, 2) if loop_s > 0 and done else 0.0,
        "engine": engine,
        "stopped_by": stopped,
        "complete": bool(written),
        "out": str(out),
    }


def _print_summary(s: dict, out: Path, written: list[Path], stream) -> None:
    print(
        f"{s['clips_rendered']} clip(s) rendered, {s['clips_skipped']} skipped, "
        f"{s['frames_rendered']} frames in {s['wall_s']:.1f} s "
        f"({s['frames_per_s']:.1f} frames/s, set-up {s['setup_s']:.1f} s, engine {s['engine']})",
        file=stream,
    )
    if s["stopped_by"]:
        print(f"stopped by {s['stopped_by']}: run the same command again to resume", file=stream)
    elif written:
        print(f"data set complete: {out.resolve()}", file=stream)
        print(f"  manifest      {manifest.path_of(out)}", file=stream)
        print(f"  clips         {out / 'clips'}/<clip>/ (videos, labels.json, joints)", file=stream)
        for p in written[1:]:
            print(f"  {p.name:<13} {p}", file=stream)
    else:
        print(
            "this shard is done; the data-set files are written by the run that finishes the last clip",
            file=stream,
        )
