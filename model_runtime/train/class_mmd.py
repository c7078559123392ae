"""Class-conditional MMD terms on the root's path and on the pose about it (options; the paper's
loss has neither).

Measured on the s32Z export, split into the root's path over a window and the body's pose
about the pelvis, MMD_a of the path was 3x its real-vs-real floor and of the pose 1.7x. The
classes travelled by too little spread (generated walks 1.01 ± 0.11 m a window, real
1.24 ± 0.37; basketball_dribble 0.05 ± 0.17 m against 0.25 ± 0.77). A critic trained on one CPU
core corrects that slowly; a fixed kernel's MMD of a small feature is a useful gradient (Li et
al. 2015; Dziugaite et al. 2015).

With ``path_mmd_weight = λ > 0`` (``pose_mmd_weight``, ``turn_mmd_weight``, ``height_mmd_weight``,
``flight_mmd_weight``, ``speed_mmd_weight``, ``limb_mmd_weight``) the generator step
adds ``λ L``:

``L = mean_c MMD^2_u(F(G(z, c)), F(x_c))``

- the path feature ``F(x)`` (:class:`PathMMDTerm`) is the root's path in metres, ``(T, 3)``
  flattened: the cumulative horizontal steps (frame 0 at the origin) and the root slot's height
  (the lowest joint's with a floor-standing root), of a root-velocity bone output;
- the pose feature (:class:`PoseMMDTerm`) is every joint's offset from the pelvis in metres,
  ``(3, T, V - 1)`` flattened, by forward kinematics of the bone output's unit directions with
  the canonical bone lengths (``offset_v = sum_u A[v, u] l_u d_u``);
- the turn feature (:class:`TurnMMDTerm`, ``turn_mmd_weight``) is the angle the body has turned
  since the first frame, in each frame (its cosine and sine; the heading of the hips and
  shoulders), ``(2, T)`` flattened;
- the height feature (:class:`HeightMMDTerm`, ``height_mmd_weight``) is, in each frame, the
  lowest joint's height above the floor and the pelvis's, ``(2, T)`` flattened: a jump's
  flight and landing, a squat's dip;
- the flight feature (:class:`FlightMMDTerm`, ``flight_mmd_weight``) is the same two heights
  each sorted over the window: how high and how low the body gets, in whatever frames;
- the limb-speed feature (:class:`SpeedMMDTerm`, ``speed_mmd_weight``) is every joint's mean
  speed about the pelvis over the window, ``(V - 1,)``: how much the arms swing and the legs
  step, whatever the phase;
- the limb feature (:class:`LimbMMDTerm`, ``limb_mmd_weight``) is, for the wrists and ankles
  alone, each one's mean speed about the pelvis and how far it ranges about its mean place over
  the window, every number scaled by its spread over the real windows, ``(2 J,)``: a swing's pace
  and size, which the 24 speeds of the speed feature leave to the slow joints of the trunk;
- for every class ``c`` present in the fake batch, ``REAL_PER_CLASS`` real windows of the class
  are drawn afresh (without replacement), and the unbiased MMD^2 of the batch's windows of
  ``c`` against them is taken with a sum of RBF kernels at 0.5, 1 and 2 times the class's median
  real feature distance (measured once);
- a class with a single fake window in the batch is left out of that step's term: without a
  fake-fake pair the estimate would only pull the window towards the real ones (towards the
  mode), not spread the class.

Shapes: ``x (N, C, T, V)``; the root is slot ``V = 0``.
"""

from __future__ import annotations

import torch

from ..motion_head import ancestor_matrix

REAL_PER_CLASS = 16
SCALES = (0.5, 1.0, 2.0)


def root_path(x: torch.Tensor, root_mean: torch.Tensor, root_scale: torch.Tensor) -> torch.Tensor:
    """``(N, C, T, V)`` bone-space windows -> ``(N, T * 3)`` root paths in metres."""
    r = root_mean[:, None] + root_scale[:, None] * x[:, :3, :, 0]  # (N, 3, T) m
    flat = torch.cumsum(r[:, :2, 1:], dim=2)
    flat = torch.cat([torch.zeros_like(flat[:, :, :1]), flat], dim=2)  # frame 0 at the origin
    return torch.cat([flat, r[:, 2:3]], dim=1).flatten(1)


def _kernel(a: torch.Tensor, b: torch.Tensor, widths: torch.Tensor) -> torch.Tensor:
    # squared distances without a square root, whose gradient at 0 (the diagonal) is not finite
    d2 = (a.pow(2).sum(1)[:, None] + b.pow(2).sum(1)[None, :] - 2 * a @ b.T).clamp(min=0)
    return sum(torch.exp(-d2 / (2 * w * w)) for w in widths)


class ClassMMDTerm:
    """``L`` of a batch against real windows of the same classes, drawn per call; a subclass
    gives the feature (:meth:`features`) and checks its input before calling this ``__init__``,
    which computes the real windows' features with it."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int,
                 generator: torch.Generator | None = None):  # fmt: skip
        self.n_classes = n_classes
        self.generator = generator
        dt, dev = real.dtype, real.device
        with torch.no_grad():
            feats = torch.cat([self.features(c) for c in real.split(2048)])  # (N, F)
        self.feats, self.index, widths = feats, [], []
        for c in range(n_classes):
            idx = (labels == c).nonzero().flatten()
            if len(idx) < 2:
                raise ValueError(f"real windows: class {c} has {len(idx)} window(s), needs 2")
            self.index.append(idx)
            sample = feats[idx[torch.randperm(len(idx), generator=generator)[:512]]]
            d = torch.pdist(sample)
            med = d.median() if len(d) else torch.ones((), dtype=dt, device=dev)
            widths.append(torch.clamp(med, min=1e-3) * torch.tensor(SCALES, dtype=dt, device=dev))
        self.widths = torch.stack(widths)  # (K, len(SCALES))

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, C, T, V)`` -> ``(N, F)``."""
        raise NotImplementedError

    def __call__(self, fake: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        p = self.features(fake)
        total, classes = p.new_zeros(()), 0
        for c in labels.unique().tolist():
            f = p[labels == c]
            n = len(f)
            if n < 2:
                continue
            idx = self.index[c]
            # without replacement: a window drawn twice would be a real-real pair at distance 0
            pick = torch.randperm(len(idx), generator=self.generator)[:REAL_PER_CLASS]
            r = self.feats[idx[pick.to(idx.device)]]
            w, m = self.widths[c], len(r)
            kff, krr = _kernel(f, f, w), _kernel(r, r, w)
            mmd = (
                (kff.sum() - kff.diagonal().sum()) / (n * (n - 1))
                + (krr.sum() - krr.diagonal().sum()) / (m * (m - 1))
                - 2 * _kernel(f, r, w).mean()
            )
            total, classes = total + mmd, classes + 1
        return total / max(classes, 1)


class PathMMDTerm(ClassMMDTerm):
    """The MMD of the root's path (:func:`root_path`)."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int,
                 root_mean, root_scale, generator: torch.Generator | None = None):  # fmt: skip
        if real.ndim != 4 or real.shape[1] < 3:
            raise ValueError(f"real windows: expected (N, C >= 3, T, V), got {tuple(real.shape)}")
        self.root_mean = torch.as_tensor(root_mean, dtype=real.dtype, device=real.device)
        self.root_scale = torch.as_tensor(root_scale, dtype=real.dtype, device=real.device)
        super().__init__(real, labels, n_classes, generator)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return root_path(x, self.root_mean, self.root_scale)


class PoseMMDTerm(ClassMMDTerm):
    """The MMD of every joint's offset from the pelvis, in metres, by forward kinematics."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int, parents,
                 bone_lengths, generator: torch.Generator | None = None):  # fmt: skip
        self.reach = bone_reach(real, parents, bone_lengths)[1:]  # the root's own offset is 0
        super().__init__(real, labels, n_classes, generator)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return (x @ self.reach.T).flatten(1)  # (N, 3, T, V - 1) m -> (N, F)


class TurnMMDTerm(ClassMMDTerm):
    """The MMD of the body's turn over the window: per frame, the horizontal direction of the
    line from the left hip and shoulder to the right ones (the two hip and two shoulder offsets
    from the pelvis by forward kinematics) relative to the first frame's, as the cosine and sine
    of the angle turned since; ``(2, T)`` flattened, the same whichever way the window faces.

    Measured on the s35C export (``kinematics.net_turn``, 100 draws per class), its draws
    hardly turn: the median net turn of a window was 3-4 degrees for swordplay, punch_box and
    basketball_dribble against 44, 31 and 13 for the real train windows (martial_arts 7 against
    27, climb 3 against 14). The pose MMD sees the
    heading only as a part of 3 x 32 x 24 values; this feature is the heading alone."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int, parents,
                 bone_lengths, sides: tuple[int, int, int, int],
                 generator: torch.Generator | None = None):  # fmt: skip
        reach = bone_reach(real, parents, bone_lengths)
        hip_l, hip_r, shoulder_l, shoulder_r = sides
        # (V,): (right hip - left hip) + (right shoulder - left shoulder) = x @ line
        self.line = reach[hip_r] - reach[hip_l] + reach[shoulder_r] - reach[shoulder_l]
        super().__init__(real, labels, n_classes, generator)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        v = x[:, :2] @ self.line  # (N, 2, T) m
        u = v / v.norm(dim=1, keepdim=True).clamp(min=1e-4)
        u0 = u[:, :, :1]  # the first frame's heading: the feature is the turn from it
        cos = u0[:, 0] * u[:, 0] + u0[:, 1] * u[:, 1]
        sin = u0[:, 0] * u[:, 1] - u0[:, 1] * u[:, 0]
        return torch.cat([cos, sin], dim=1)  # (N, 2T)


class HeightMMDTerm(ClassMMDTerm):
    """The MMD of the body's height over the window: per frame, the lowest joint's height above
    the floor (the root slot of a floor-standing root, in metres) and the pelvis's (that height
    less the lowest joint's offset from the pelvis, by forward kinematics); ``(2, T)``
    flattened.

    Measured on the s38A export (100 draws per class against the train windows), the pelvis
    bobbed in the classes that stand (its median range over a window: basketball_dribble 0.10 m
    against 0.025, swordplay 0.15 against 0.045) and the jumps hardly left the ground (0.19 m
    against 0.45; the lower foot at most 0.08 m up against 0.21 on the test windows), so the
    evaluation classifier took 45 % of the jumps for sit_stand. The path MMD carries the lowest
    joint's height as a third of a feature that the horizontal travel dominates; this feature is
    the height alone. With it (weight 2, s39B), the dribble's range fell to 0.043 m and
    recognition rose from 0.647 to 0.672 against the same 40 minutes without it."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int, parents,
                 bone_lengths, root_mean, root_scale, clearance: bool,
                 generator: torch.Generator | None = None):  # fmt: skip
        self.reach = bone_reach(real, parents, bone_lengths)  # (V, V); row 0 is the root's
        self.z_mean, self.z_scale = float(root_mean[2]), float(root_scale[2])
        self.clearance = clearance  # the root slot's z is the lowest joint's height, not its own
        super().__init__(real, labels, n_classes, generator)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        z = self.z_mean + self.z_scale * x[:, 2, :, 0]  # (N, T) m above the floor
        below = (x[:, 2] @ self.reach.T).min(dim=2).values  # (N, T): the lowest joint's offset
        lowest, pelvis = (z, z - below) if self.clearance else (z + below, z)  # from the pelvis
        return torch.cat([lowest, pelvis], dim=1)  # (N, 2T)


class FlightMMDTerm(HeightMMDTerm):
    """The MMD of the heights a window reaches, whatever the frames: the lowest joint's and the
    pelvis's heights of :class:`HeightMMDTerm`, each sorted over the window; ``(2, T)``
    flattened. Sorted, a take-off at frame 5 and one at frame 20 give the same feature, so a
    window that never leaves the ground is as far from every real jump as it is from one; frame
    by frame, a draw that stays down lies between real jumps that fly at different frames.

    Measured on the s49A export (200 draws of jump against the real windows), the lower foot's
    highest point over a window had a median of 0.04 m against 0.21 m on the train windows and
    0.32 m on the test windows: most draws never left the ground, trained with the frame-by-frame
    height MMD at weight 2. The pelvis's lowest point, a jump's crouch, had a median of 0.67 m
    against 0.60 and 0.55 m."""

    def features(self, x: torch.Tensor) -> torch.Tensor:
        t = x.shape[2]
        h = super().features(x).reshape(len(x), 2, t)
        return torch.sort(h, dim=2).values.flatten(1)  # (N, 2T)


class SpeedMMDTerm(ClassMMDTerm):
    """The MMD of how fast each joint moves about the pelvis: per joint, its mean speed (metres a
    frame) over the window, by forward kinematics of the bone directions; ``(V - 1,)``.

    Measured on the s45A export (``kinematics.limb_speed``, 100 draws per class against the
    train windows), generated walks swing their wrists at 0.57x real speed and jumps at 0.36x,
    runs move their ankles at 0.41x, and swordplay shuffles its feet at 1.43x. The pose MMD sees
    the motion only as the change of 3 x 32 x 24 positions, which the pose itself dominates;
    this feature is the motion alone, and the same whatever frame a swing starts in."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int, parents,
                 bone_lengths, generator: torch.Generator | None = None):  # fmt: skip
        self.reach = bone_reach(real, parents, bone_lengths)[1:]  # the root's own offset is 0
        super().__init__(real, labels, n_classes, generator)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return mean_speed(x @ self.reach.T)  # (N, V - 1)


class LimbMMDTerm(ClassMMDTerm):
    """The MMD of the limbs' pace: for each of ``joints`` (the wrists and ankles), its mean speed
    about the pelvis over the window (metres a frame) and its spread about its mean offset from
    the pelvis (the root of the summed variance of its three coordinates over the window,
    metres); ``(2 J,)``, each number divided by its standard deviation over the real windows of
    every class, so that a wrist's swing counts as much as an ankle's step.

    Measured on the s47A export (``kinematics.limb_speed``, 100 draws per class against the
    train windows), trained with the 24-joint speed MMD, generated walks still swung their
    wrists at 0.56x real speed and jumps at 0.33x, and runs moved their ankles at 0.45x; the
    timing sheet showed the main pose component swinging with a much smaller amplitude than the
    real one. The speed feature weighs these four joints as 4 of 24 numbers; this one is them
    alone, with the size of the swing beside its pace."""

    def __init__(self, real: torch.Tensor, labels: torch.Tensor, n_classes: int, parents,
                 bone_lengths, joints, generator: torch.Generator | None = None):  # fmt: skip
        joints = list(joints)
        if not joints or min(joints) < 1 or max(joints) >= real.shape[3]:
            raise ValueError(f"limb joints: expected slots 1..{real.shape[3] - 1}, got {joints}")
        self.reach = bone_reach(real, parents, bone_lengths)[joints]  # (J, V)
        self.scale = torch.ones(2 * len(joints), dtype=real.dtype, device=real.device)
        with torch.no_grad():
            raw = torch.cat([self.features(c) for c in real.split(2048)])  # (N, 2 J)
        self.scale = raw.std(0).clamp(min=1e-4)
        super().__init__(real, labels, n_classes, generator)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        off = x @ self.reach.T  # (N, 3, T, J) m from the pelvis
        speed = mean_speed(off)  # (N, J)
        spread = (off.var(2, unbiased=False).sum(1) + 1e-10).sqrt()  # (N, J)
        return torch.cat([speed, spread], dim=1) / self.scale  # (N, 2 J)


def mean_speed(offsets: torch.Tensor) -> torch.Tensor:
    """``(N, 3, T, J)`` offsets in metres -> ``(N, J)``: each one's mean speed over the window,
    metres a frame. A still joint's speed is 0 with a finite gradient, where a plain norm's is
    not."""
    return (torch.diff(offsets, dim=2).pow(2).sum(1) + 1e-10).sqrt().mean(1)


def bone_reach(real: torch.Tensor, parents, bone_lengths) -> torch.Tensor:
    """``R (V, V)`` for bone-space windows ``real (N, 3, T, V)``: ``real @ R.T`` is every joint's
    offset from the pelvis in metres (``R[v, u] = l_u`` for each bone ``u`` on the path from the
    root to ``v``; row 0, the root's, is 0); dtype and device of ``real``. Raises ``ValueError``
    naming a wrong shape or a skeleton of another size."""
    if real.ndim != 4 or real.shape[1] != 3:
        raise ValueError(f"real windows: expected (N, 3, T, V), got {tuple(real.shape)}")
    if len(parents) != real.shape[3] or len(bone_lengths) != real.shape[3]:
        raise ValueError(
            f"parents / bone_lengths: {len(parents)} / {len(bone_lengths)} entries for "
            f"{real.shape[3]} slots"
        )
    a = torch.as_tensor(ancestor_matrix(parents), dtype=real.dtype, device=real.device)
    return a * torch.as_tensor(bone_lengths, dtype=real.dtype, device=real.device)[None, :]
