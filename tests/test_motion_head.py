"""The bone-output head (model_runtime.motion_head): FK with exact lengths, smoothing, unit
bones, planted feet, its config fields, and numpy against torch."""

import numpy as np
import pytest
from model_support import random_params

from model_runtime import motion_head as mh
from model_runtime.config import GeneratorConfig
from model_runtime.numpy_backend import NumpyGenerator
from model_runtime.skeletons import get_skeleton

SK = get_skeleton("ntu25")
PARENTS = SK.parents
NAMES = SK.joint_names
BINOMIAL = (1 / 16, 4 / 16, 6 / 16, 4 / 16, 1 / 16)
CHILD = [v for v, p in enumerate(PARENTS) if p >= 0]
PAR = [p for p in PARENTS if p >= 0]


def bones_config(**kw) -> GeneratorConfig:
    rng = np.random.default_rng(3)
    lengths = [0.0] + rng.uniform(0.03, 0.45, 24).tolist()
    base = dict(
        n_classes=3,
        latent_dim=16,
        t_size=32,
        mlp_dim=2,
        widths=(16, 16, 8, 8, 8),
        output="bones",
        smooth_taps=BINOMIAL,
        bone_lengths=lengths,
        root_mean=[0.1, -0.2, 0.95],
        root_scale=[1.5, 2.0, 0.4],
    )
    template = rng.uniform(-0.55, 0.55, (25, 3))
    template[0] = 0.0
    base["bone_template"] = template.tolist()
    return GeneratorConfig(**{**base, **kw})


def bone_lengths(joints):
    j = np.asarray(joints, np.float64)
    return np.linalg.norm(j[..., CHILD, :] - j[..., PAR, :], axis=-1)


def test_fk_gives_exact_bone_lengths_for_random_outputs():
    cfg = bones_config()
    rng = np.random.default_rng(0)
    raw = rng.uniform(-1, 1, (7, 3, 32, 25)).astype(np.float32)
    joints = mh.bones_to_joints(mh.apply_head(raw, cfg), cfg)
    assert joints.shape == (7, 32, 25, 3) and joints.dtype == np.float32
    want = np.asarray(cfg.bone_lengths)[CHILD]
    # float32 rounding only: positions of a few metres carry ~2.4e-7 m each
    assert np.abs(bone_lengths(joints) - want).max() < 2e-6
    root = np.asarray(cfg.root_mean) + np.asarray(cfg.root_scale) * mh.smooth_time(raw, BINOMIAL)[
        :, :, :, 0
    ].transpose(0, 2, 1)
    assert np.abs(joints[:, :, 0] - root).max() < 1e-5


def test_joints_to_bones_inverts_fk():
    cfg = bones_config(smooth_taps=())
    rng = np.random.default_rng(1)
    raw = mh.apply_head(rng.uniform(-0.9, 0.9, (4, 3, 16, 25)).astype(np.float32), cfg)
    joints = mh.bones_to_joints(raw, cfg)
    back = mh.joints_to_bones(joints, PARENTS, cfg.root_mean, cfg.root_scale)
    assert np.abs(back - raw).max() < 1e-5


def test_canonical_body_measures_medians_and_covers_the_root():
    rng = np.random.default_rng(2)
    cfg = bones_config(smooth_taps=())
    joints = mh.bones_to_joints(mh.apply_head(rng.uniform(-1, 1, (5, 3, 16, 25)), cfg), cfg)
    body = mh.canonical_body(joints, PARENTS)
    assert np.allclose(body["bone_lengths"], cfg.bone_lengths, atol=1e-6)
    dirs = mh.joints_to_bones(joints, PARENTS, body["root_mean"], body["root_scale"])
    mean_dir = dirs[:, :, :, 1:].mean(axis=(0, 2)).T  # (V - 1, 3)
    assert np.allclose(body["bone_template"][1:], mean_dir, atol=1e-5)
    x = mh.joints_to_bones(joints, PARENTS, body["root_mean"], body["root_scale"])
    assert np.abs(x[:, :, :, 0]).max() < 1.0  # every real root position inside tanh's range


def test_smoothing_keeps_constants_and_removes_the_frame_rate():
    t = 32
    const = np.full((2, 3, t, 25), 0.7, np.float32)
    assert np.abs(mh.smooth_time(const, BINOMIAL) - 0.7).max() < 1e-6
    alt = np.tile(np.array([1.0, -1.0], np.float32), t // 2).reshape(1, 1, t, 1)
    out = mh.smooth_time(alt, BINOMIAL)
    # binomial taps have a zero at the Nyquist frequency: only the replicated edges keep some
    assert np.abs(out[0, 0, 2:-2, 0]).max() < 1e-6
    assert np.abs(out).max() <= 1.0


@pytest.mark.parametrize("taps", [(0.5, 0.5), (0.2, 0.2, 0.2), (1.5, -0.25, -0.25), (np.nan,)])
def test_bad_smoothing_taps_are_refused(taps):
    with pytest.raises(ValueError, match="smooth_taps"):
        bones_config(smooth_taps=taps)


def test_config_names_missing_and_bad_bone_fields():
    with pytest.raises(ValueError, match="bone_lengths"):
        bones_config(bone_lengths=None)
    with pytest.raises(ValueError, match="bone_lengths.*KneeLeft"):
        bones_config(bone_lengths=[0.0] * 13 + [-0.1] + [0.2] * 11)
    with pytest.raises(ValueError, match="root_scale"):
        bones_config(root_scale=[1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="output"):
        bones_config(output="rotations")
    cfg = bones_config(plant_feet=True)
    again = GeneratorConfig.from_json(cfg.to_json())
    assert again == cfg and again.has_normalisation


# A body of human proportions: hips 8 cm, thighs 42 cm, shins 40 cm, feet 12 cm, the rest 10 cm
WALKER_LENGTHS = [0.0] + [0.1] * 24
for _v, _l in ((12, 0.08), (16, 0.08), (13, 0.42), (17, 0.42), (14, 0.40), (18, 0.40),
               (15, 0.12), (19, 0.12)):  # fmt: skip
    WALKER_LENGTHS[_v] = _l


def _skating_walker(t: int = 40, fps: float = 30.0, bent: bool = True, speed: float = 0.5):
    """A rigid body gliding +Y at ``speed`` m/s; the left foot on the floor for frames 0-19, the
    right foot for frames 20-39 (the other foot lifted 0.3 m): every contact skates. With
    ``bent`` the knees are bent (the legs can reach 27 cm to either side of the hip at the
    ankle's height), else the legs are straight and cannot reach anything off the vertical."""
    cfg = bones_config(smooth_taps=(), bone_lengths=WALKER_LENGTHS)
    dirs = np.zeros((3, 25))
    dirs[2, :] = -1.0  # every bone points down ...
    for v in (2, 3, 20, 1):  # ... but the spine, neck and head point up
        dirs[:, v] = (0, 0, 1)
    for v in (4, 5, 6, 7, 21, 22):
        dirs[:, v] = (-1, 0, 0)
    for v in (8, 9, 10, 11, 23, 24):
        dirs[:, v] = (1, 0, 0)
    dirs[:, 12], dirs[:, 16] = (-1, 0, 0), (1, 0, 0)  # hips sideways
    dirs[:, 15], dirs[:, 19] = (0, 1, 0), (0, 1, 0)  # toes forward
    if bent:
        for thigh, shin in ((13, 14), (17, 18)):
            dirs[:, thigh] = (0, 0.35, -1) / np.linalg.norm((0, 0.35, -1))
            dirs[:, shin] = (0, -0.35, -1) / np.linalg.norm((0, -0.35, -1))
    raw = np.repeat(dirs[:, None, :], t, axis=1)[None].astype(np.float32)
    joints = mh.bones_to_joints(raw, cfg).astype(np.float64)  # root at root_mean
    joints[..., 2] -= joints[0, 0, NAMES.index("AnkleLeft"), 2] - 0.02  # ankles 2 cm up
    left = [NAMES.index(n) for n in ("HipLeft", "KneeLeft", "AnkleLeft", "FootLeft")]
    right = [NAMES.index(n) for n in ("HipRight", "KneeRight", "AnkleRight", "FootRight")]
    lift = np.zeros((t, 25))
    lift[:20, right[1:]] = 0.3
    lift[20:, left[1:]] = 0.3
    joints[0, :, :, 2] += lift
    joints[0, :, :, 1] += np.arange(t)[:, None] * speed / fps
    return joints.astype(np.float32), left, right, fps


def test_planted_feet_stay_still_during_known_contacts():
    joints, left, right, fps = _skating_walker()
    before = mh.foot_contacts(joints, fps, NAMES)
    assert before[0, 1:20, 0].all() and not before[0, 1:20, 1].any()
    assert before[0, 21:, 1].all() and not before[0, 21:, 0].any()
    out = mh.plant_feet(joints, fps, NAMES)
    ankle_l, ankle_r = NAMES.index("AnkleLeft"), NAMES.index("AnkleRight")
    for ankle, frames in ((ankle_l, slice(0, 20)), (ankle_r, slice(20, 40))):
        slide = np.linalg.norm(np.diff(out[0, frames, ankle, :2], axis=0), axis=-1)
        raw = np.linalg.norm(np.diff(joints[0, frames, ankle, :2], axis=0), axis=-1)
        assert slide.max() < 1e-5 and raw.min() > 0.016  # 0.5 m/s at 30 fps before
        # held where the foot was on average, at its own height
        assert np.allclose(out[0, frames, ankle], joints[0, frames, ankle].mean(axis=0), atol=1e-5)
    assert np.abs(bone_lengths(out) - bone_lengths(joints)).max() < 1e-5  # IK keeps lengths
    legs = set(left[1:] + right[1:])
    rest = [v for v in range(25) if v not in legs]
    assert np.array_equal(out[..., rest, :], joints[..., rest, :])  # root and body keep their path
    assert np.array_equal(out[0, :20, right], joints[0, :20, right])  # the swinging leg too
    assert np.linalg.norm(np.diff(out[0], axis=0), axis=-1).max() < 0.35


def test_a_foot_out_of_reach_gets_a_straight_leg_and_keeps_its_lengths():
    joints, left, *_, fps = _skating_walker(bent=False)
    out = mh.plant_feet(joints, fps, NAMES)
    assert np.abs(bone_lengths(out) - bone_lengths(joints)).max() < 1e-5
    ankle = left[2]
    slide = np.linalg.norm(np.diff(out[0, :20, ankle, :2], axis=0), axis=-1).sum()
    raw = np.linalg.norm(np.diff(joints[0, :20, ankle, :2], axis=0), axis=-1).sum()
    assert slide < 0.99 * raw  # the leg swings towards the anchor as far as it reaches
    hip, knee = left[0], left[1]
    thigh, shin = out[0, :20, knee] - out[0, :20, hip], out[0, :20, ankle] - out[0, :20, knee]
    cos = (thigh * shin).sum(-1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shin, axis=-1)
    assert cos.min() > 0.999  # straight


def test_planting_lifts_bodies_out_of_the_floor_and_leaves_flight_alone():
    joints, *_, fps = _skating_walker()
    sunk = joints.copy()
    sunk[..., 2] -= 0.1
    out = mh.plant_feet(sunk, fps, NAMES)
    assert out[..., 2].min() >= -1e-6
    flying = joints.copy()
    flying[..., 2] += 0.5  # no foot near the floor: nothing to plant
    assert np.array_equal(mh.plant_feet(flying, fps, NAMES), flying)


def test_to_joints_plants_feet_only_when_the_model_asks():
    kw = dict(smooth_taps=(), root_scale=[3.0, 3.0, 1.0], fps=30.0, bone_lengths=WALKER_LENGTHS)
    cfg = bones_config(**kw)
    joints, *_, fps = _skating_walker()
    raw = mh.joints_to_bones(joints, PARENTS, cfg.root_mean, cfg.root_scale)
    plain = mh.to_joints(raw, cfg)
    assert np.abs(plain[:, :, 0] - joints[:, :, 0]).max() < 1e-5  # the root is kept
    cleaned = mh.plant_feet(plain, fps, NAMES)
    assert np.abs(cleaned - plain).max() > 0.1  # there is skating to remove
    planted = mh.to_joints(raw, bones_config(**kw, plant_feet=True))
    assert np.abs(planted - cleaned).max() < 1e-6


def test_numpy_generator_output_is_a_valid_body():
    cfg = bones_config()
    g = NumpyGenerator(cfg, random_params(cfg, 5))
    rng = np.random.default_rng(0)
    out = g(rng.standard_normal((6, 16)).astype(np.float32), np.array([0, 1, 2, 0, 1, 2]))
    norms = np.linalg.norm(out[:, :, :, 1:], axis=1)
    assert np.abs(norms - 1).max() < 1e-6
    want = np.asarray(cfg.bone_lengths)[CHILD]
    assert np.abs(bone_lengths(mh.to_joints(out, cfg)) - want).max() < 2e-6


class TestTorch:
    @pytest.fixture(autouse=True)
    def _torch(self):
        self.torch = pytest.importorskip("torch")

    def test_head_equals_numpy(self):
        from model_runtime.torch_backend.networks import OutputHead

        cfg = bones_config()
        rng = np.random.default_rng(4)
        x = rng.uniform(-1, 1, (5, 3, 32, 25)).astype(np.float32)
        got = OutputHead(cfg)(self.torch.from_numpy(x)).numpy()
        want = mh.apply_head(x, cfg)
        assert np.abs(got - want).max() < 1e-6  # the same float32 operations in the same order

    def test_head_is_differentiable(self):
        from model_runtime.torch_backend.networks import OutputHead

        head = OutputHead(bones_config()).double()
        x = self.torch.rand(2, 3, 8, 25, dtype=self.torch.float64, requires_grad=True)
        assert self.torch.autograd.gradcheck(head, (x,), eps=1e-6, atol=1e-5)

    @pytest.mark.parametrize("headroom", [1.0, 2.0])
    def test_generators_agree_on_a_bone_output_model(self, headroom):
        from model_runtime.torch_backend import TorchGenerator
        from model_runtime.torch_backend.networks import Generator

        cfg = bones_config(root_headroom=headroom)
        params = random_params(cfg, 9)
        rng = np.random.default_rng(1)
        z = rng.standard_normal((5, 16)).astype(np.float32)
        lab = np.array([0, 1, 2, 1, 0])
        noise = [rng.standard_normal((5, 1, t, v)).astype(np.float32) for t, v in
                 NumpyGenerator(cfg, params).noise_shapes()]  # fmt: skip
        a = NumpyGenerator(cfg, params)(z, lab, noise)
        b = TorchGenerator(cfg, params)(z, lab, noise)
        with self.torch.no_grad():
            c = Generator.from_params(cfg, params)(z, lab, noise).numpy()
        # outputs are unit vectors and a root in [-h, h]: float32 rounding through 7 blocks
        assert np.abs(a - b).max() < 1e-5 and np.abs(a - c).max() < 1e-5
        assert not set(Generator(cfg).state_dict()) - set(params)  # the head adds no keys


def test_root_velocity_slots_sum_into_the_path():
    rng = np.random.default_rng(8)
    cfg0 = bones_config(smooth_taps=())
    joints = mh.bones_to_joints(mh.apply_head(rng.uniform(-1, 1, (3, 3, 16, 25)), cfg0), cfg0)
    joints[:, :, :, :2] -= joints[:, :1, :1, :2]  # each path starts at x = y = 0
    body = mh.canonical_body(joints, PARENTS, root_velocity=True)
    assert body["root_velocity"] is True
    cfg = bones_config(smooth_taps=(), **body)
    x = mh.joints_to_bones(joints, PARENTS, cfg.root_mean, cfg.root_scale, root_velocity=True)
    steps = np.diff(joints[:, :, 0, :2], axis=1)
    want = (steps - np.asarray(cfg.root_mean[:2])) / np.asarray(cfg.root_scale[:2])
    assert np.allclose(x[:, :2, 1:, 0].transpose(0, 2, 1), want, atol=1e-5)
    back = mh.bones_to_joints(x, cfg)
    assert np.abs(back - joints).max() < 1e-4  # float32 steps summed over 16 frames


def test_root_clearance_slot_is_the_lowest_joint_and_puts_it_there():
    rng = np.random.default_rng(9)
    cfg0 = bones_config(smooth_taps=())
    joints = mh.bones_to_joints(mh.apply_head(rng.uniform(-1, 1, (3, 3, 16, 25)), cfg0), cfg0)
    joints[:, :, :, :2] -= joints[:, :1, :1, :2]
    body = mh.canonical_body(joints, PARENTS, root_velocity=True, root_clearance=True)
    assert body["root_clearance"] is True
    cfg = bones_config(smooth_taps=(), **body)
    x = mh.joints_to_bones(joints, PARENTS, cfg.root_mean, cfg.root_scale, True, True)
    lowest = joints[..., 2].min(axis=2)  # (N, T): what the slot's z holds, normalised
    want = (lowest - cfg.root_mean[2]) / cfg.root_scale[2]
    assert np.allclose(x[:, 2, :, 0], want, atol=1e-5)
    assert np.abs(mh.bones_to_joints(x, cfg) - joints).max() < 1e-4  # the inverse
    # The same slot under another pose: the pelvis moves, the lowest joint stays at its height.
    other = x.copy()
    other[:, :, :, 1:] = mh.apply_head(rng.uniform(-1, 1, (3, 3, 16, 25)), cfg0)[:, :, :, 1:]
    moved = mh.bones_to_joints(other, cfg)
    assert np.allclose(moved[..., 2].min(axis=2), lowest, atol=1e-5)
    assert np.abs(moved[:, :, 0, 2] - joints[:, :, 0, 2]).max() > 0.05
    # Without the flag the same slot is the pelvis's height.
    plain = mh.bones_to_joints(x, bones_config(smooth_taps=(), **{**body, "root_clearance": False}))
    assert np.allclose(plain[:, :, 0, 2], lowest, atol=1e-5)


def test_planting_eases_in_and_out_with_the_contact_weight():
    joints, left, right, fps = _skating_walker()
    w = mh.contact_weights(joints, fps, NAMES)
    assert np.all((w >= 0) & (w <= 1))
    # A foot 8 cm up is between the full-contact height and none: half planted at most.
    high = joints.copy()
    high[0, :, left[2:], 2] += 0.06
    wh = mh.contact_weights(high, fps, NAMES)[0, 1:20, 0]
    assert np.all((wh > 0.2) & (wh < 0.8)) and np.ptp(wh) < 1e-6
    ankle = left[2]
    anchor = high[0, :20, ankle, :2].mean(axis=0)
    raw = np.linalg.norm(high[0, :20, ankle, :2] - anchor, axis=-1)
    for passes in (1, 2):  # each pass moves it by the weight's share (the height keeps it)
        out = mh.plant_feet(high, fps, NAMES, passes=passes)
        gap = np.linalg.norm(out[0, :20, ankle, :2] - anchor, axis=-1)
        assert np.allclose(gap, raw * (1 - wh[0]) ** passes, atol=1e-5)


def test_a_second_pass_holds_a_foot_the_first_only_slowed():
    # 1.1 m/s is between full contact (0.7) and none (1.5): the first pass halves the slide,
    # which brings it under 0.7 m/s, so the second holds the foot still
    joints, left, _, fps = _skating_walker(t=12, speed=1.1)
    ankle = left[2]
    w = mh.contact_weights(joints, fps, NAMES)[0, 1:, 0]
    assert np.allclose(w, 0.5, atol=1e-3)
    slides = []
    for passes in (0, 1, 2):
        out = mh.plant_feet(joints, fps, NAMES, passes=passes)
        slides.append(np.linalg.norm(np.diff(out[0, :, ankle, :2], axis=0), axis=-1).max())
    assert slides[0] == pytest.approx(1.1 / fps, rel=1e-4)
    assert slides[1] == pytest.approx(slides[0] / 2, rel=0.05)
    assert slides[2] < 1e-5
    assert mh.PLANT_PASSES == 2
    default = mh.plant_feet(joints, fps, NAMES)
    assert np.array_equal(default, mh.plant_feet(joints, fps, NAMES, passes=2))


def test_the_lift_out_of_the_floor_is_spread_and_never_short():
    joints, *_, fps = _skating_walker()
    dip = joints.copy()
    dip[0, 10:12, :, 2] -= 0.1  # two frames sunk 10 cm (8 cm under the floor)
    out = mh.plant_feet(dip, fps, NAMES)
    assert out[..., 2].min() >= -1e-6
    lift = out[0, :, 0, 2] - dip[0, :, 0, 2]
    hard = np.maximum(-dip[0, :, :, 2].min(axis=1), 0.0)  # the per-frame depth
    assert np.all(lift >= hard - 1e-6)
    # the lift itself changes gently: a third of the per-frame depth's jolt
    assert np.abs(np.diff(lift, 2)).max() < np.abs(np.diff(hard, 2)).max() / 3


def test_a_velocity_slot_is_as_steady_at_frame_0_as_after_it():
    joints, *_ = _skating_walker()  # gliding at 0.5 m/s from its first frame
    slot = mh.encode_root(joints, velocity=True)
    assert np.allclose(slot[:, 0, :2], slot[:, 1, :2]) and np.abs(slot[:, 1, 1]).max() > 0.01
    one = mh.encode_root(joints[:, :1], velocity=True)
    assert np.array_equal(one[:, 0, :2], np.zeros((1, 2)))


def _loud(params: dict, gain: float) -> dict:
    """``params`` with the last block's temporal weights and bias times ``gain``: its
    pre-activation grows, so the root slot's activation is pushed towards saturation."""
    out = dict(params)
    for key in ("st_gcn_networks.6.tcn.0.weight", "st_gcn_networks.6.tcn.0.bias"):
        out[key] = params[key] * np.float32(gain)
    return out


def test_root_headroom_widens_only_the_root_slot_as_h_tanh_y_over_h():
    """Same weights, headroom 1 and 2, no smoothing: every bone slot is unchanged, and the root
    slot is ``2 tanh(atanh(r) / 2)`` of the plain model's ``r``, past 1 where tanh saturates."""
    plain = bones_config(smooth_taps=(), bone_template=None)
    wide = bones_config(smooth_taps=(), bone_template=None, root_headroom=2.0)
    params = _loud(random_params(plain, 7), 8.0)
    rng = np.random.default_rng(2)
    z = rng.standard_normal((8, 16)).astype(np.float32)
    lab = np.arange(8) % 3
    noise = [rng.standard_normal((8, 1, t, v)).astype(np.float32) for t, v in
             NumpyGenerator(plain, params).noise_shapes()]  # fmt: skip
    a = NumpyGenerator(plain, params)(z, lab, noise)
    b = NumpyGenerator(wide, params)(z, lab, noise)
    assert np.array_equal(a[..., 1:], b[..., 1:])
    r = a[..., 0].astype(np.float64)
    ok = np.abs(r) < 0.999  # atanh is exact enough away from saturation
    assert ok.mean() > 0.3 and (~ok).mean() > 0.05  # both regimes are exercised
    assert np.abs(b[..., 0][ok] - 2 * np.tanh(np.arctanh(r[ok]) / 2)).max() < 1e-4
    assert np.abs(b[..., 0]).max() > 1.5 and np.abs(b[..., 0]).max() <= 2.0


@pytest.mark.parametrize("bad", [0.5, 9.0, True, "2", float("nan")])
def test_bad_root_headroom_is_refused(bad):
    with pytest.raises(ValueError, match="root_headroom"):
        bones_config(root_headroom=bad)


def test_root_headroom_is_for_a_bone_output():
    with pytest.raises(ValueError, match="root_headroom is for output 'bones'"):
        GeneratorConfig(n_classes=3, latent_dim=16, t_size=32, mlp_dim=2, root_headroom=2.0)
