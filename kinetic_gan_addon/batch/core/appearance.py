"""Per-clip appearance of the procedural body: skin, hair, clothes and their patterns (numpy only).

:func:`draw` draws every value from a numpy generator; :func:`vertex_colors` paints a
:class:`~.body.Body` with them (linear RGBA per vertex; the renderer shows them as the mesh's
colour attribute in every engine). Regions are found on the rest pose (T-pose, facing −Y):

- skin: the Monk Skin Tone scale (10 published sRGB tones, #f6ede4 to #292420), a continuous
  position on it drawn uniformly, interpolated in linear RGB;
- hair: none, short or long (colour only: the scalp, and for long hair the back of the head
  down to the neck), black, browns, blond, red or grey;
- top: a torso garment with sleeves to the shoulder, the upper arm or the wrist;
- bottoms (the body's silhouette, :data:`.body.BOTTOMS`): trousers to the ankle, shorts or a
  skirt ending above the knee;
- shoes: the feet and up to 2–12 cm above the ankle;
- each garment: a colour (HSV, value 0.08–0.9, saturation 0–0.85) and a pattern: solid,
  stripes (period 3–12 cm), checks or two-tone noise (sum of three random plane waves), with
  a second colour;
- eyes, brows and lips: darker marks on the face.
"""

import colorsys
import hashlib

import numpy as np

from ...deps import rigs
from .body import Body

J = rigs.J

MONK_SKIN_TONES = (
    "f6ede4", "f3e7db", "f7ead0", "eadaba", "d7bd96", "a07e56", "825c43", "604134", "3a312a",
    "292420",
)  # fmt: skip
HAIR_COLOURS = {
    "black": "1c1a19",
    "dark_brown": "3b2a20",
    "brown": "6a4e37",
    "blond": "b89a64",
    "red": "8a4325",
    "grey": "9a958f",
}
HAIR_STYLES = ("none", "short", "long")
PATTERNS = ("solid", "stripes", "checks", "noise")
SLEEVES = ("none", "short", "long")


def clip_rng(seed: int, clip: str) -> np.random.Generator:
    """The generator of a clip's body and appearance: from the spec's seed and the clip's name
    (setup, replication and action: the clip seed is the spec seed + replication − 1)."""
    digest = hashlib.sha256(f"{seed}:{clip}".encode()).digest()
    return np.random.default_rng(
        [int.from_bytes(digest[i : i + 4], "little") for i in (0, 4, 8, 12)]
    )


def srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _hex(h: str) -> np.ndarray:
    return srgb_to_linear([int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4)])


def skin_rgb(tone: float) -> np.ndarray:
    """Linear RGB at ``tone`` ∈ [0, 9] on the Monk scale (0 lightest)."""
    tones = np.array([_hex(h) for h in MONK_SKIN_TONES])
    i = min(int(np.floor(tone)), 8)
    f = tone - i
    return tones[i] * (1 - f) + tones[i + 1] * f


def _colour(rng) -> list:
    h, s, v = rng.uniform(0, 1), rng.uniform(0, 0.85), rng.uniform(0.08, 0.9)
    return [round(float(c), 4) for c in srgb_to_linear(colorsys.hsv_to_rgb(h, s, v))]


def _garment(rng) -> dict:
    g = {"colour": _colour(rng), "pattern": PATTERNS[int(rng.integers(len(PATTERNS)))]}
    g["colour2"] = _colour(rng)
    g["period_m"] = round(float(rng.uniform(0.03, 0.12)), 4)
    g["waves"] = [[round(float(x), 4) for x in rng.normal(size=3)] for _ in range(3)]
    return g


def draw(rng: np.random.Generator) -> dict:
    """Every appearance value of one clip (plain JSON types)."""
    hair = list(HAIR_COLOURS)[int(rng.integers(len(HAIR_COLOURS)))]
    return {
        "skin_tone": round(float(rng.uniform(0.0, 9.0)), 4),  # Monk scale position, 0 … 9
        "hair_style": HAIR_STYLES[int(rng.choice(3, p=(0.1, 0.55, 0.35)))],
        "hair_colour": hair,
        "sleeves": SLEEVES[int(rng.choice(3, p=(0.15, 0.45, 0.4)))],
        "top": _garment(rng),
        "bottoms": _garment(rng),
        "shoes": {"colour": _colour(rng), "height_m": round(float(rng.uniform(0.02, 0.12)), 4)},
        "shorts_hem_m": round(float(rng.uniform(0.05, 0.2)), 4),  # above the knee
        "waist_m": round(float(rng.uniform(0.0, 0.08)), 4),  # above SpineBase
    }


def _pattern(g: dict, p: np.ndarray) -> np.ndarray:
    """(N,) in [0, 1]: the share of the second colour at rest points ``p``."""
    k = 2 * np.pi / g["period_m"]
    if g["pattern"] == "stripes":
        return (np.sin(k * p[:, 2]) > 0).astype(np.float64)
    if g["pattern"] == "checks":
        return ((np.sin(k * p[:, 0]) > 0) ^ (np.sin(k * p[:, 2]) > 0)).astype(np.float64)
    if g["pattern"] == "noise":
        s = sum(np.sin(k * 0.6 * p @ np.asarray(w) + i) for i, w in enumerate(g["waves"]))
        return (s > 0.3).astype(np.float64)
    return np.zeros(len(p))


def vertex_colors(body: Body, rest_joints: np.ndarray, app: dict, bottoms: str) -> np.ndarray:
    """(N, 4) linear RGBA of the body's vertices, and nothing random: ``app`` holds every draw."""
    v = body.vertices
    kinds = np.array([p.name.split(".")[0] for p in body.parts])[body.part]
    P = {n: rest_joints[i] for n, i in J.items()}
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    base = lambda n: kinds == n  # noqa: E731
    col = np.tile(skin_rgb(app["skin_tone"]), (len(v), 1))
    head = base("head") | base("jaw") | base("nose")
    # hair
    hz = P["Head"][2]
    if app["hair_style"] != "none":
        scalp = base("head") & ((z > hz + 0.045) | ((y > 0.0) & (z > hz - 0.02)))
        if app["hair_style"] == "long":
            scalp |= (
                (base("head") | base("jaw") | base("neck")) & (y > 0.02) & (z > P["Neck"][2] - 0.03)
            )
        col[scalp] = _hex(HAIR_COLOURS[app["hair_colour"]])
    # face marks (on the front half of the head)
    front = head & (y < P["Head"][1] - 0.05)
    for sx in (-1, 1):
        eye = front & ((x - sx * 0.032) ** 2 / 0.014**2 + (z - hz - 0.005) ** 2 / 0.009**2 < 1)
        col[eye] = _hex("2a211c")
        brow = front & (np.abs(x - sx * 0.033) < 0.02) & (np.abs(z - hz - 0.027) < 0.005)
        col[brow] = col[brow] * 0.35
    lips = front & (np.abs(x) < 0.022) & (np.abs(z - hz + 0.05) < 0.007)
    col[lips] = col[lips] * np.array([0.75, 0.45, 0.45])
    # garments
    waist = P["SpineBase"][2] + app["waist_m"]
    arm = base("deltoid") | base("upperarm") | base("forearm")
    torso = base("chest") | base("abdomen") | base("shoulder") | base("pelvis") | base("skirt")
    neck_line = base("neck") & (z < P["SpineShoulder"][2] + 0.01)
    top = (torso | neck_line) & (z >= waist)
    shoulder_x = 0.5 * (abs(P["ShoulderLeft"][0]) + abs(P["ShoulderRight"][0]))
    elbow_x = 0.5 * (abs(P["ElbowLeft"][0]) + abs(P["ElbowRight"][0]))
    wrist_x = 0.5 * (abs(P["WristLeft"][0]) + abs(P["WristRight"][0]))
    reach = {"none": shoulder_x + 0.02, "short": shoulder_x + 0.4 * (elbow_x - shoulder_x),
             "long": wrist_x - 0.01}[app["sleeves"]]  # fmt: skip
    top |= arm & (np.abs(x) < reach)
    legs = base("thigh") | base("shin") | base("calf")
    knee_z = 0.5 * (P["KneeLeft"][2] + P["KneeRight"][2])
    ankle_z = 0.5 * (P["AnkleLeft"][2] + P["AnkleRight"][2])
    hem = {"trousers": ankle_z + 0.03, "shorts": knee_z + app["shorts_hem_m"],
           "skirt": knee_z + 0.12}[bottoms]  # fmt: skip
    low = (torso & (z < waist)) | (legs & (z > hem)) | base("skirt")
    shoe = base("foot") | ((legs | base("foot")) & (z < ankle_z + app["shoes"]["height_m"]))
    for mask, g in ((top & ~low, app["top"]), (low & ~shoe, app["bottoms"])):
        share = _pattern(g, v[mask])[:, None]
        col[mask] = (1 - share) * np.asarray(g["colour"]) + share * np.asarray(g["colour2"])
    col[shoe] = np.asarray(app["shoes"]["colour"])
    return np.concatenate([col, np.ones((len(v), 1))], axis=1)
