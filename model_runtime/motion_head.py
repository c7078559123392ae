"""The output head of a bone-output generator, in numpy: fixed smoothing, unit bones and FK.

A model with ``GeneratorConfig.output == "bones"`` reads the synthesis network's
``(N, 3, T, V)`` tanh output as a body, not as 25 free points:

- slot 0 (the root joint, SpineBase) is the root position, normalised per axis:
  ``metres = root_mean + root_scale * x`` (``root_scale`` is the largest deviation of the train
  windows from the mean, so every real root position lies inside tanh's range); with
  ``root_velocity`` its x and y are the root's step from the previous frame instead (normalised
  the same way), summed into a path that starts at x = y = 0, so a little noise in the output is
  a little noise in speed, not metres of jitter in position; with ``root_clearance`` its z
  is the height of the body's lowest joint above the floor, and the pelvis is placed at the
  height that puts that joint there, so a body stands on the floor whatever pose its bones
  take (with the pelvis's own height a bent-knee pose floats and a straight one sinks); with
  ``root_headroom`` h > 1 the network's last activation gives this slot ``h tanh(y / h)``, so
  it reaches ±h: a value near the data's largest (a run's step) is not held at tanh's
  saturation;
- slot ``v > 0`` is the direction of the bone ``parent(v) -> v`` in the world frame.

The head is the network's last, parameter-free layer (torch twin: ``torch_backend.networks.OutputHead``):

1. ``smooth_taps``, when given, low-pass every channel along T (edge frames replicated), so the
   output cannot shake at the frame rate whatever the noise maps do;
2. for a bone output, the template pose ``bone_template`` (the train windows' mean unit
   direction of every bone) is added to the bone slots, so the network learns a residual around
   a standing body rather than 24 directions from nothing;
3. every bone slot is divided by its norm: a unit direction.

:func:`bones_to_joints` then places the joints by forward kinematics with the canonical bone
lengths ``bone_lengths`` (the medians of the train windows), so every bone has exactly its length in
every frame. :func:`joints_to_bones` is the inverse used to put real windows in the same space.

Shapes: raw ``(N, C, T, V)``; joints ``(N, T, V, 3)`` in metres, Z up.
"""

from __future__ import annotations

import numpy as np

EPS = 1e-12  # added to the squared norm of a bone direction (a zero vector stays finite)
ROOT = 0


def check_taps(taps) -> np.ndarray:
    """Smoothing taps as float64 ``(K,)``: an odd count, finite, non-negative, summing to 1."""
    t = np.asarray(taps, np.float64).reshape(-1)
    if t.size % 2 != 1 or not np.all(np.isfinite(t)) or (t < 0).any():
        raise ValueError(f"smooth_taps: expected an odd number of finite taps >= 0, got {taps}")
    if abs(t.sum() - 1.0) > 1e-6:
        raise ValueError(f"smooth_taps: the taps must sum to 1, they sum to {t.sum():.6g}")
    return t


def ancestor_matrix(parents) -> np.ndarray:
    """``M (V, V)``: ``M[v, u] = 1`` when bone ``u`` (``parent(u) -> u``) lies on the path from
    the root to joint ``v`` (``u = v`` included, the root's own slot never)."""
    v_count = len(parents)
    m = np.zeros((v_count, v_count))
    for v in range(v_count):
        u, seen = v, 0
        while parents[u] >= 0:
            m[v, u] = 1.0
            u = parents[u]
            seen += 1
            if seen > v_count:
                raise ValueError(f"parents: joint {v} does not reach the root (a cycle)")
    return m


def smooth_time(x: np.ndarray, taps) -> np.ndarray:
    """Low-pass ``x (N, C, T, V)`` along T with ``taps``; edge frames are replicated."""
    t = check_taps(taps).astype(np.float32)
    h = t.size // 2
    if h == 0:
        return x
    n_t = x.shape[2]
    idx = np.clip(np.arange(-h, n_t + h), 0, n_t - 1)
    xp = x[:, :, idx]
    out = t[0] * xp[:, :, :n_t]
    for k in range(1, t.size):
        out += t[k] * xp[:, :, k : k + n_t]
    return out


def unit_bones(x: np.ndarray, template=None) -> np.ndarray:
    """Every slot but the root's (plus ``template (V, 3)`` when given) divided by its norm over
    C: unit bone directions."""
    out = np.array(x, np.float32, copy=True)
    d = out[..., ROOT + 1 :]
    if template is not None:
        d += np.asarray(template, np.float32).T[:, None, ROOT + 1 :]  # (C, 1, V - 1)
    d /= np.sqrt((d * d).sum(axis=1, keepdims=True) + np.float32(EPS))
    return out


def apply_head(x: np.ndarray, config) -> np.ndarray:
    """The head of ``config`` (smoothing, then unit bones for a bone output) on ``(N, C, T, V)``."""
    if config.smooth_taps:
        x = smooth_time(x, config.smooth_taps)
    if config.output == "bones":
        x = unit_bones(x, config.bone_template)
    return x


def bones_to_joints(raw: np.ndarray, config) -> np.ndarray:
    """``(N, 3, T, V)`` head output -> ``(N, T, V, 3)`` joints in metres (FK, exact lengths)."""
    from .skeletons import get_skeleton

    x = np.asarray(raw, np.float32)
    parents = get_skeleton(config.skeleton).parents
    lengths = np.asarray(config.bone_lengths, np.float64)
    reach = (ancestor_matrix(parents) * lengths[None, :]).astype(np.float32)  # (V, U)
    pts = x.transpose(0, 2, 3, 1)  # (N, T, V, 3)
    root = decode_root(pts[:, :, ROOT], config.root_mean, config.root_scale,
                       getattr(config, "root_velocity", False))  # fmt: skip
    dirs = pts.copy()
    dirs[:, :, ROOT] = 0.0
    body = np.matmul(reach, dirs)  # (V, U) @ (N, T, U, 3): (N, T, V, 3) joints from the root
    if getattr(config, "root_clearance", False):  # z was the lowest joint's height
        root[..., 2] -= body[..., 2].min(axis=2)
    return (root[:, :, None] + body).astype(np.float32)


def to_joints(raw: np.ndarray, config, plant: bool | None = None) -> np.ndarray:
    """A generator's ``(N, 3, T, V)`` output -> ``(N, T, V, 3)`` metres, for either output kind:
    FK for bones (then planted feet when ``plant``, by default ``config.plant_feet``), the
    stored per-axis (or global) range for joints."""
    if config.output == "bones":
        joints = bones_to_joints(raw, config)
        if config.plant_feet if plant is None else plant:
            from .skeletons import get_skeleton

            joints = plant_feet(joints, config.fps, get_skeleton(config.skeleton).joint_names)
        return joints
    from .normalisation import to_metres

    return to_metres(raw, config.norm_min, config.norm_max, np.float32)


FOOT_JOINTS = (("AnkleLeft", "FootLeft"), ("AnkleRight", "FootRight"))
# A foot is fully in contact below these (m, m/s; a swinging foot moves 2-4 m/s) and not at
# all above the second values; between them its weight falls linearly, so planting eases in
# and out instead of switching on and off (a switch is a jolt of the whole body).
CONTACT_HEIGHT = (0.06, 0.10)  # height of the lower of ankle and toe above the floor
CONTACT_SPEED = (0.7, 1.5)  # horizontal speed of the foot's mid-point
PLANT_PASSES = 2  # planting passes (see plant_feet)
LIFT_WINDOW = 5  # frames: the lift out of the floor is spread over this many (see plant_feet)


def _ramp(x: np.ndarray, full: float, zero: float) -> np.ndarray:
    return np.clip((zero - x) / (zero - full), 0.0, 1.0)


def contact_weights(joints: np.ndarray, fps: float, names) -> np.ndarray:
    """``(N, T, 2)`` weights in [0, 1]: how much the left/right foot is in ground contact between
    frame t-1 and t (frame 0: 0), from the higher of its two heights (the lower of ankle and toe,
    in each frame) and its mid-point's horizontal speed (see ``CONTACT_HEIGHT``,
    ``CONTACT_SPEED``)."""
    j = np.asarray(joints, np.float64)
    out = np.zeros(j.shape[:2] + (2,))
    for f, (ankle, toe) in enumerate(FOOT_JOINTS):
        a, b = j[:, :, names.index(ankle)], j[:, :, names.index(toe)]
        low = np.minimum(a[..., 2], b[..., 2])  # (N, T)
        height = np.maximum(low[:, 1:], low[:, :-1])
        mid = 0.5 * (a + b)[..., :2]
        speed = np.linalg.norm(np.diff(mid, axis=1), axis=-1) * fps  # (N, T-1)
        out[:, 1:, f] = _ramp(height, *CONTACT_HEIGHT) * _ramp(speed, *CONTACT_SPEED)
    return out


def foot_contacts(joints: np.ndarray, fps: float, names) -> np.ndarray:
    """``(N, T, 2)`` bool: the frames where a foot is fully in contact (weight 1 in
    :func:`contact_weights`)."""
    return contact_weights(joints, fps, names) >= 1.0


def _window_max_mean(x: np.ndarray, k: int) -> np.ndarray:
    """``(N, T)`` -> a running maximum over ``k`` frames, then a running mean over ``k``: never
    below ``x`` (every mean covers k maxima that each include the frame), and smooth."""
    h = k // 2
    n_t = x.shape[1]
    idx = np.clip(np.arange(-h, n_t + h), 0, n_t - 1)
    xp = x[:, idx]
    mx = np.max([xp[:, i : i + n_t] for i in range(k)], axis=0)
    mp = mx[:, idx]
    return np.mean([mp[:, i : i + n_t] for i in range(k)], axis=0)


LEGS = tuple((f"Hip{s}", f"Knee{s}", f"Ankle{s}", f"Foot{s}") for s in ("Left", "Right"))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _anchored(ankle: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Where each ankle should be: ``ankle (N, T, 3)``, per-frame contact ``weight (N, T)``.
    Within a run of frames with weight > 0 the anchor is the run's weighted mean ankle position
    in x and y; each frame's target is its own position moved towards the anchor by its weight
    (all the way at weight 1). Frames out of contact keep their position."""
    n, t = weight.shape
    on = weight > 0
    start = on & ~np.concatenate([np.zeros((n, 1), bool), on[:, :-1]], axis=1)
    run = np.cumsum(start.ravel()).reshape(n, t) - 1  # the run each frame is in (when on)
    ids, w = run[on], weight[on]
    total = np.bincount(ids, weights=w)
    anchor = np.stack([np.bincount(ids, weights=w * ankle[..., k][on]) for k in (0, 1)], 1)
    anchor /= total[:, None]
    out = np.array(ankle, copy=True)
    out[on, :2] += w[:, None] * (anchor[ids] - ankle[on, :2])
    return out


def _reach(hip, knee, ankle, toe, target):
    """Two-bone IK: knee and ankle (and the toe, carried with the ankle) that put the ankle at
    ``target`` with the thigh and shin lengths of every frame, the knee bent to the side it was
    bent before (towards the toes for a straight leg). A target out of reach gets a straight leg
    pointing at it. All ``(M, 3)``."""
    l1 = np.linalg.norm(knee - hip, axis=-1)
    l2 = np.linalg.norm(ankle - knee, axis=-1)
    v = target - hip
    dist = np.linalg.norm(v, axis=-1)
    d = np.clip(dist, np.abs(l1 - l2) + 1e-9, (l1 + l2) * (1.0 - 1e-9))
    u = _unit(v)
    along = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d)
    across = np.sqrt(np.maximum(l1 * l1 - along * along, 0.0))
    bend = (knee - hip) - u * ((knee - hip) * u).sum(-1, keepdims=True)
    toes = (toe - ankle) - u * ((toe - ankle) * u).sum(-1, keepdims=True)
    straight = np.linalg.norm(bend, axis=-1, keepdims=True) < 1e-4
    side = _unit(np.where(straight, toes, bend))
    new_knee = hip + u * along[:, None] + side * across[:, None]
    new_ankle = hip + u * d[:, None]
    return new_knee, new_ankle, toe + (new_ankle - ankle)


def _plant_pass(j: np.ndarray, fps: float, names) -> None:
    """One planting pass of :func:`plant_feet` on ``j (N, T, V, 3)`` in place."""
    w = contact_weights(j, fps, names)  # (N, T, 2): steps t-1 -> t
    w_next = np.concatenate([w[:, 1:], np.zeros_like(w[:, :1])], axis=1)
    per_frame = np.maximum(w, w_next)
    for f, leg in enumerate(LEGS):
        hip, knee, ankle, toe = (names.index(x) for x in leg)
        on = per_frame[..., f] > 0
        if not on.any():
            continue
        target = _anchored(j[:, :, ankle], per_frame[..., f])
        k, a, t = _reach(j[:, :, hip][on], j[:, :, knee][on], j[:, :, ankle][on],
                         j[:, :, toe][on], target[on])  # fmt: skip
        j[:, :, knee][on], j[:, :, ankle][on], j[:, :, toe][on] = k, a, t


def plant_feet(joints: np.ndarray, fps: float, names, passes: int = PLANT_PASSES) -> np.ndarray:
    """Feet that stay where they touch the ground: ``(N, T, V, 3)`` metres -> the same.

    Each foot in contact (:func:`contact_weights`, per frame the larger weight of the steps into
    and out of it) is held at its contact run's mean position by two-bone IK on the thigh and
    shin (:func:`_reach`), partly where the weight is below 1, so planting eases in and out
    (:func:`_anchored`); the foot keeps its orientation. The root and the upper body keep their
    path, so the body travels as fast as the generator moved it, and every bone keeps its
    length. A target out of the leg's reach gets a straight leg towards it (the foot slides by
    what is left). This runs ``passes`` times: a pass slows the frames at the edge of a contact,
    so the next one finds them in contact and holds them too (measured on 64 draws of the
    bundled model: walking feet slide at 0.61 m/s after one pass, 0.48 after two, 0.47 after
    three; real walks 0.44). Then the body is lifted wherever its lowest joint is under the
    floor (ground penetration), by a lift spread over ``LIFT_WINDOW`` frames
    (:func:`_window_max_mean`), never less than the depth, so it does not jolt up and down.
    """
    j = np.array(joints, np.float64, copy=True)
    if not all(n in names for leg in LEGS for n in leg):
        return j.astype(np.float32)
    for _ in range(int(passes)):
        _plant_pass(j, fps, names)
    under = np.maximum(-j[..., 2].min(axis=2), 0.0)  # (N, T)
    if under.any():
        j[..., 2] += _window_max_mean(under, LIFT_WINDOW)[:, :, None]
    return j.astype(np.float32)


def encode_root(joints: np.ndarray, velocity: bool, clearance: bool = False) -> np.ndarray:
    """``(N, T, V, 3)`` joints in metres -> ``(N, T, 3)``, the root slot's quantity before
    normalising: the root position, or with ``velocity`` the step from the previous frame in x
    and y (frame 0: frame 1's step; the decoder ignores it); z is the root's height, or with
    ``clearance`` the lowest joint's."""
    j = np.asarray(joints, np.float64)
    root = j[:, :, ROOT]
    r = np.array(root, np.float64, copy=True)
    if velocity:
        r[:, 1:, :2] = np.diff(root[..., :2], axis=1)
        # frame 0 has no step of its own: it repeats frame 1's, so the slot is as steady as the
        # motion (the decoder ignores it; a 0 there put a jump into the data's first step)
        r[:, 0, :2] = r[:, 1, :2] if r.shape[1] > 1 else 0.0
    if clearance:
        r[..., 2] = j[..., 2].min(axis=2)
    return r


def decode_root(x: np.ndarray, root_mean, root_scale, velocity: bool) -> np.ndarray:
    """The root slot ``(N, T, 3)`` -> metres (the inverse of :func:`encode_root` after the
    normalisation; a velocity path starts at x = y = 0)."""
    r = np.asarray(root_mean, np.float32) + np.asarray(root_scale, np.float32) * np.asarray(x)
    if velocity:
        steps = r[..., :2].copy()
        steps[:, 0] = 0.0
        r = r.copy()
        r[..., :2] = np.cumsum(steps, axis=1)
    return r.astype(np.float32)


def joints_to_bones(
    joints: np.ndarray,
    parents,
    root_mean,
    root_scale,
    root_velocity: bool = False,
    root_clearance: bool = False,
) -> np.ndarray:
    """``(N, T, V, 3)`` metres -> ``(N, 3, T, V)``: normalised root (clipped to ±1) and unit
    bone directions, the space of a bone-output model."""
    j = np.asarray(joints, np.float64)
    out = np.empty(j.shape, np.float64)
    root = (encode_root(j, root_velocity, root_clearance) - np.asarray(root_mean)) / np.asarray(
        root_scale
    )
    out[:, :, ROOT] = np.clip(root, -1.0, 1.0)
    child = np.array([v for v, p in enumerate(parents) if p >= 0])
    par = np.array([p for p in parents if p >= 0])
    d = j[:, :, child] - j[:, :, par]
    out[:, :, child] = d / np.sqrt((d * d).sum(-1, keepdims=True) + EPS)
    return out.transpose(0, 3, 1, 2).astype(np.float32)


def canonical_body(
    joints: np.ndarray, parents, root_velocity: bool = False, root_clearance: bool = False
) -> dict:
    """Bone lengths (median over all frames of ``joints (N, T, V, 3)``, root 0), the root's
    per-axis mean and scale (largest deviation from the mean, times 1.02) and the template pose
    (mean unit direction of every bone, root 0)."""
    j = np.asarray(joints, np.float64)
    lengths = np.zeros(j.shape[2])
    for v, p in enumerate(parents):
        if p >= 0:
            lengths[v] = float(np.median(np.linalg.norm(j[:, :, v] - j[:, :, p], axis=-1)))
    root = encode_root(j, root_velocity, root_clearance).reshape(-1, 3)
    mean = root.mean(0)
    scale = np.maximum(np.abs(root - mean).max(0) * 1.02, 1e-3)
    child = [v for v, p in enumerate(parents) if p >= 0]
    par = [p for p in parents if p >= 0]
    d = j[:, :, child] - j[:, :, par]
    d /= np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    template = np.zeros((j.shape[2], 3))
    template[child] = d.reshape(-1, len(child), 3).mean(0)
    return {
        "bone_lengths": lengths.tolist(),
        "root_mean": mean.tolist(),
        "root_scale": scale.tolist(),
        "bone_template": template.tolist(),
        "root_velocity": bool(root_velocity),
        "root_clearance": bool(root_clearance),
    }
