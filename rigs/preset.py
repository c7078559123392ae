"""Rig presets: which target bones each source segment (role) drives. Format in docs/RIGS.md."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from .skeleton import NTU_JOINTS, PRESET_DIR, ROLES

FORMAT = "kinetic-gan-rig-preset"
VERSION = 1
_KEYS = {
    "format",
    "version",
    "name",
    "label",
    "description",
    "root",
    "roles",
    "points",
    "twist",
    "hierarchy",
}
_EXTRA_KEYS = {"ntu_joints", "ntu_parents", "bones"}  # ntu25.json also holds the reference rig


class PresetError(ValueError):
    """A malformed preset or one that does not fit a rig; the message names file, field, bones."""


@dataclass
class Preset:
    """A mapping from roles to target bones.

    :param roles: role name (``rigs.ROLE_NAMES``) -> chain of bone names, parent first.
    :param root: the bone that receives the root translation (``pose_bone.location``).
    :param points: optional NTU joint -> ``(bone, fraction)`` rest point on the rig (0 = head,
        1 = tail); the joints not given are taken from the chains (docs/RIGS.md).
    :param twist: optional twist bones outside the chains (children of a limb bone, e.g. UE5's
        ``upperarm_twist_01_l``): bone -> ``(role, fraction)``; the bone takes the role's
        rotation with only ``fraction`` of its twist relative to the role's parent.
    :param hierarchy: optional bone -> parent of the whole rig, for documentation and tests.
    :param confidence: 1.0 for a hand-made preset, auto_map's score otherwise.
    :param unmapped: roles auto_map could not place.
    :param evidence: auto_map's role -> ``{"score", "source", "note"}``: how the role was found
        (``name``, ``topology``, ``geometry``) and why it is uncertain.
    :param notes: auto_map's remarks on the whole rig (e.g. an up axis other than +Z).
    """

    name: str
    roles: dict[str, list[str]]
    root: str | None = None
    points: dict[str, tuple[str, float]] = field(default_factory=dict)
    twist: dict[str, tuple[str, float]] = field(default_factory=dict)
    label: str = ""
    description: str = ""
    hierarchy: dict[str, str | None] | None = None
    confidence: float = 1.0
    unmapped: list[str] = field(default_factory=list)
    path: str | None = None
    evidence: dict[str, dict] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def uncertain(self) -> list[str]:
        """Roles auto_map found with a score below 0.75 (see ``evidence``)."""
        return [r for r, e in self.evidence.items() if e.get("score", 1.0) < 0.75]

    def bones(self) -> list[str]:
        """Every bone the rig must have: the roles' chains and the root.

        ``points`` and ``twist`` may name bones a rig lacks (e.g. fingers, twist bones): those
        points fall back to the chain-derived ones, those twist bones are skipped.
        """
        out = [b for chain in self.roles.values() for b in chain]
        if self.root:
            out.append(self.root)
        return list(dict.fromkeys(out))

    def to_dict(self) -> dict:
        d = {"format": FORMAT, "version": VERSION, "name": self.name}
        if self.label:
            d["label"] = self.label
        if self.description:
            d["description"] = self.description
        d["root"] = self.root
        d["roles"] = {k: list(v) for k, v in self.roles.items()}
        if self.points:
            d["points"] = {k: [b, float(f)] for k, (b, f) in self.points.items()}
        if self.twist:
            d["twist"] = {k: [r, float(f)] for k, (r, f) in self.twist.items()}
        if self.hierarchy:
            d["hierarchy"] = dict(self.hierarchy)
        return d

    def save(self, path) -> Path:
        """Write the preset as JSON (temporary file in the same folder, renamed into place)."""
        path = Path(path)
        text = json.dumps(self.to_dict(), indent=2, ensure_ascii=False) + "\n"
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        # created like any new file (0666 less the umask), not 0600 as mkstemp would
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    def validate(self, bone_names) -> None:
        """Raise one :class:`PresetError` listing every missing and duplicate bone."""
        have = set(bone_names)
        where = f"preset {self.name!r}" + (f" ({self.path})" if self.path else "")
        missing = [b for b in self.bones() if b not in have]
        seen: dict[str, str] = {}
        dups = []
        for role, chain in self.roles.items():
            for b in chain:
                if b in seen:
                    dups.append(f"{b} ({seen[b]}, {role})")
                seen[b] = role
        problems = []
        bad_roles = [r for r in self.roles if r not in ROLES]
        if bad_roles:
            problems.append(f"unknown roles: {', '.join(bad_roles)} (known: {', '.join(ROLES)})")
        bad_joints = [j for j in self.points if j not in NTU_JOINTS]
        if bad_joints:
            problems.append(f"points name unknown NTU joints: {', '.join(bad_joints)}")
        bad_twist = [b for b, (r, _) in self.twist.items() if r not in self.roles]
        if bad_twist:
            problems.append(f"twist bones whose role is not mapped: {', '.join(bad_twist)}")
        if missing:
            problems.append(f"bones not in the rig: {', '.join(missing)}")
        if dups:
            problems.append(f"bones used by more than one role: {', '.join(dups)}")
        if problems:
            raise PresetError(f"{where}: " + "; ".join(problems))


def builtin_presets() -> list[str]:
    """Names of the presets shipped in ``rigs/presets/``."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.json"))


def load_preset(name_or_path) -> Preset:
    """Load a built-in preset by name (``"rigify"``, ``"mixamo"``, ...) or a preset file by path."""
    if isinstance(name_or_path, Preset):
        return name_or_path
    s = str(name_or_path)
    builtin = PRESET_DIR / f"{s}.json"
    path = builtin if ("/" not in s and "\\" not in s and builtin.is_file()) else Path(s)
    if not path.is_file():
        raise PresetError(
            f"no preset {s!r}: not a file and not one of {', '.join(builtin_presets())}"
        )
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")  # a UTF-8 byte-order mark is skipped
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        raise PresetError(
            f"{path}:{line}: not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {e.start}); "
            "save the preset as UTF-8"
        ) from None
    return parse_preset(text, str(path))


def _line_of(text: str, needle: str) -> int:
    for i, line in enumerate(text.splitlines(), 1):
        if needle in line:
            return i
    return 0


def _is_fraction(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _no_constant(where: str, text: str):
    def refuse(name: str):  # NaN, Infinity, -Infinity: not JSON, and no bone fraction
        line = _line_of(text, name)
        raise PresetError(f"{where}:{line}: {name} is not a number a preset may hold")

    return refuse


def parse_preset(text: str, where: str = "<preset>") -> Preset:
    """Parse preset JSON text; errors name the file, line and field."""

    def pairs(items):
        d = {}
        for k, v in items:
            if k in d:
                line = _line_of(text, json.dumps(k))
                raise PresetError(f"{where}:{line}: duplicate key {k!r}")
            d[k] = v
        return d

    if text.startswith("\ufeff"):
        text = text[1:]
    try:
        doc = json.loads(text, object_pairs_hook=pairs, parse_constant=_no_constant(where, text))
    except json.JSONDecodeError as e:
        raise PresetError(f"{where}:{e.lineno}: not valid JSON: {e.msg}") from None
    except RecursionError:
        raise PresetError(f"{where}: JSON nested too deeply to be a rig preset") from None

    def fail(msg, needle=None):
        line = _line_of(text, needle) if needle else 0
        raise PresetError(f"{where}:{line}: {msg}" if line else f"{where}: {msg}")

    if not isinstance(doc, dict):
        fail("the top level must be a JSON object")
    if doc.get("format") != FORMAT:
        fail(f"field 'format' must be {FORMAT!r}, got {doc.get('format')!r}", '"format"')
    if doc.get("version") != VERSION:
        fail(f"field 'version' must be {VERSION}, got {doc.get('version')!r}", '"version"')
    unknown = set(doc) - _KEYS - _EXTRA_KEYS
    if unknown:
        k = sorted(unknown)[0]
        fail(f"unknown field {k!r} (known: {', '.join(sorted(_KEYS))})", f'"{k}"')
    roles = doc.get("roles")
    if not isinstance(roles, dict) or not roles:
        fail("field 'roles' must be a non-empty object role -> [bones]", '"roles"')
    out_roles = {}
    for role, chain in roles.items():
        if role not in ROLES:
            fail(f"roles: unknown role {role!r} (known: {', '.join(ROLES)})", f'"{role}"')
        if isinstance(chain, str):
            chain = [chain]
        if (
            not isinstance(chain, list)
            or not chain
            or not all(isinstance(b, str) and b for b in chain)
        ):
            fail(
                f"roles.{role}: must be a bone name or a non-empty list of bone names", f'"{role}"'
            )
        out_roles[role] = chain
    for key, what in (("points", "NTU joint -> [bone, fraction]"), ("twist", "bone -> [role, fraction]"),
                      ("hierarchy", "bone -> parent")):  # fmt: skip
        if doc.get(key) is not None and not isinstance(doc[key], dict):
            fail(
                f"field {key!r} must be an object {what}, got {type(doc[key]).__name__}", f'"{key}"'
            )
    points = {}
    for joint, spec in (doc.get("points") or {}).items():
        if joint not in NTU_JOINTS:
            fail(f"points: unknown NTU joint {joint!r}", f'"{joint}"')
        ok = isinstance(spec, list) and len(spec) == 2 and isinstance(spec[0], str)
        if not ok or not _is_fraction(spec[1]):
            fail(
                f"points.{joint}: must be [bone, fraction] with fraction 0 = head, 1 = tail "
                "(a finite number)",
                f'"{joint}"',
            )
        points[joint] = (spec[0], float(spec[1]))
    twist = {}
    for bone, spec in (doc.get("twist") or {}).items():
        ok = isinstance(spec, list) and len(spec) == 2 and spec[0] in out_roles
        if not ok or not _is_fraction(spec[1]):
            fail(
                f"twist.{bone}: must be [role, fraction] with a role of this preset and a "
                "finite fraction",
                f'"{bone}"',
            )
        twist[bone] = (spec[0], float(spec[1]))
    root = doc.get("root")
    if root is not None and not isinstance(root, str):
        fail("field 'root' must be a bone name or null", '"root"')
    hierarchy = doc.get("hierarchy")
    bad = [
        b for b, par in (hierarchy or {}).items() if par is not None and not isinstance(par, str)
    ]
    if bad:
        fail(f"hierarchy.{bad[0]}: the parent must be a bone name or null", f'"{bad[0]}"')
    for key in ("name", "label", "description"):
        if doc.get(key) is not None and not isinstance(doc[key], str):
            fail(f"field {key!r} must be a string", f'"{key}"')
    name = doc.get("name") or Path(where).stem
    return Preset(
        name=str(name),
        roles=out_roles,
        root=root,
        points=points,
        twist=twist,
        label=str(doc.get("label", "")),
        description=str(doc.get("description", "")),
        hierarchy=hierarchy,
        path=where,
    )
