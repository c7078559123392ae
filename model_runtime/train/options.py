"""Training options (one dataclass; the CLI maps onto it one to one)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields

from ..config import AUTHORS_D_WIDTHS, AUTHORS_WIDTHS


@dataclass
class TrainOptions:
    data: str = ""  # npz data set (keys x, y, class_names, norm_min, norm_max, fps, split)
    out: str = "runs/train"  # run folder: last.pt, log.jsonl, PNGs
    arch: str = "kinetic"  # "kinetic" (Kinetic-GAN) or "cgan" (the MLP baseline)
    steps: int = 20000  # total critic (D) steps; a G step follows every n_critic-th one
    batch: int = 32  # batch size
    lr: float = 2e-4  # Adam learning rate (G and D)
    # the last fraction of ``steps`` over which both rates fall to 0 along a half cosine
    # (StyleGAN's ramp-down; .loop.rampdown_factor); 0 = a constant rate
    lr_rampdown: float = 0.0
    beta1: float = 0.5  # Adam beta1
    beta2: float = 0.999  # Adam beta2
    eps: float = 1e-8  # Adam epsilon
    n_critic: int = 5  # D steps per G step
    lambda_gp: float = 10.0  # gradient-penalty weight
    ema: float = 0.0  # EMA decay of G weights per G step (0 = off; e.g. 0.999)
    latent_dim: int = 512  # z size
    mlp_dim: int = 4  # mapping-network depth
    widths: tuple[int, ...] = AUTHORS_WIDTHS  # generator block widths 0..4
    d_widths: tuple[int, ...] = AUTHORS_D_WIDTHS  # discriminator block widths 0..5
    balance: bool = True  # class-balanced batches (else uniform over windows)
    # the G step's labels hold every class at least twice (as far as the batch allows; the rest
    # as a batch's): the class-conditional terms (.class_mmd, .timing_term) leave out a class
    # with fewer than two draws in the batch, and a balanced batch of 32 over 13 classes leaves
    # out about 28 % of the classes each step
    g_class_pairs: bool = False
    split: str = "train"  # which windows to train on ("train" or "all")
    seed: int = 0  # seeds every random draw of the run
    device: str = "auto"  # "auto" (cuda if present), "cpu", "cuda"
    threads: int = 2  # torch CPU threads
    ckpt_every: int = 500  # write last.pt every this many D steps (and on SIGINT/SIGTERM)
    sample_every: int = 2000  # contact sheet + loss curve every this many D steps (0 = off)
    log_every: int = 25  # jsonl line every this many D steps
    time_limit: float = 0.0  # stop (with a checkpoint) after this many seconds of this process
    init_from: str = ""  # start from G/D weights of a carry-forward file (fresh optimisers)
    init_parts: str = "gd"  # what --init-from loads: "gd" (G, EMA G and D) or "g" (D starts fresh)
    d_warmup: int = 0  # the first this many D steps train D only (a fresh critic catches up)
    bone_weight: float = 0.0  # weight of the bone-length term in L_G (0 = the paper's loss)
    output: str = "joints"  # generator output: "joints" (the paper's) or "bones" (root + FK)
    smooth_taps: tuple[float, ...] = ()  # fixed temporal low-pass as G's last layer (odd count)
    root_velocity: bool = False  # "bones": the root slot holds per-frame steps, not positions
    root_clearance: bool = False  # "bones": the root slot's z is the lowest joint's height
    # "bones": the root slot reaches ±h, not tanh's ±1 (GeneratorConfig.root_headroom); with
    # --init-from the loaded G starts from its old function with the large root values widened
    root_headroom: float = 1.0
    projection: bool = False  # the critic's score gains a class projection term (.projection)
    aux_weight: float = 0.0  # weight of an auxiliary classifier's cross-entropy in L_G (.aux)
    # initial std of G's label embedding (0: torch's N(0, 1)); sqrt(latent_dim / classes) gives
    # the label as much of the mapping's input as z (the K-wide embedding beside 512 z values
    # otherwise carries 2.5 % of it)
    label_std: float = 0.0
    # weight of the motion-statistics term in L_G (.motion_term: per-class speed, acceleration
    # and root speed matched to the real windows; 0 = off)
    motion_weight: float = 0.0
    # the motion term also matches, frame by frame, the class's mean body motion and root speed
    # (real windows are steady from their first frame to their last; .motion_term)
    motion_profiles: bool = False
    # the motion term also matches second moments of each class's root travel over a window
    # (mean speed squared, net displacement squared): the spread of a class, not only its mean
    motion_spread: bool = False
    # weight of a class-conditional MMD of the root's path against real windows in L_G
    # (.class_mmd; a root-velocity bone output; 0 = off)
    path_mmd_weight: float = 0.0
    # weight of a class-conditional MMD of the pose about the pelvis (every joint's offset from
    # it, by forward kinematics) against real windows in L_G (.class_mmd; a bone output; 0 = off)
    pose_mmd_weight: float = 0.0
    # weight of a class-conditional MMD of the body's heading over the window (its horizontal
    # hip and shoulder line, frame by frame) against real windows in L_G (.class_mmd; a bone
    # output; 0 = off)
    turn_mmd_weight: float = 0.0
    # weight of a class-conditional MMD of the body's height over the window (the lowest joint's
    # and the pelvis's above the floor, frame by frame) against real windows in L_G
    # (.class_mmd; a bone output; 0 = off)
    height_mmd_weight: float = 0.0
    # weight of a class-conditional MMD of the same two heights each sorted over the window (how
    # high and how low the body gets, whatever the frames: a jump's flight) in L_G (.class_mmd;
    # a bone output; 0 = off)
    flight_mmd_weight: float = 0.0
    # weight of a class-conditional MMD of each joint's mean speed about the pelvis over the
    # window (the arms' swing, the legs' stepping) against real windows in L_G (.class_mmd; a
    # bone output; 0 = off)
    speed_mmd_weight: float = 0.0
    # weight of a class-conditional MMD of the wrists' and ankles' pace and swing about the
    # pelvis (each one's mean speed and spread over the window) against real windows in L_G
    # (.class_mmd; a bone output; 0 = off)
    limb_mmd_weight: float = 0.0
    # weight of the timing term in L_G (.timing_term: a class's draws may not all move at the
    # same frames of the window, as real windows, cut anywhere in a take, do not; a bone output)
    timing_weight: float = 0.0
    # weight of the floor term in L_G (.sink_term: a draw's pelvis may not sink lower above its
    # lowest joint than its class's real windows do; a bone output; 0 = off)
    sink_weight: float = 0.0
    # the auxiliary classifier has one more output, "generated", learnt on the critic's fake
    # batches (.aux), so G cannot keep fooling a classifier that has stopped learning
    aux_fake_class: bool = False
    # the critic also sees each frame's change from the frame before as extra input channels
    # (.critic_inputs); a critic of --init-from without them is widened, scoring as before
    critic_velocity: bool = False
    # "bones": half the draws are mirrored left/right (GeneratorConfig.mirror_draws), in training
    # as in the exported model: the critic sees a distribution as symmetric as the mirrored data
    mirror_draws: bool = False

    def __post_init__(self):
        self.widths = tuple(int(w) for w in self.widths)
        self.d_widths = tuple(int(w) for w in self.d_widths)
        self.smooth_taps = tuple(float(t) for t in self.smooth_taps)
        if self.output not in ("joints", "bones"):
            raise ValueError(
                f"TrainOptions.output: expected 'joints' or 'bones', got {self.output!r}"
            )
        if self.projection and self.arch != "kinetic":
            raise ValueError("TrainOptions.projection is for arch 'kinetic'")
        if self.output == "bones" and self.arch != "kinetic":
            raise ValueError("TrainOptions.output 'bones' is for arch 'kinetic'")
        if self.arch not in ("kinetic", "cgan"):
            raise ValueError(f"TrainOptions.arch: expected 'kinetic' or 'cgan', got {self.arch!r}")
        if self.n_critic < 1 or self.batch < 2 or self.steps < 0:
            raise ValueError("TrainOptions: n_critic >= 1, batch >= 2, steps >= 0 required")
        if not 0.0 <= self.lr_rampdown <= 1.0:
            raise ValueError(
                f"TrainOptions.lr_rampdown: expected in [0, 1], got {self.lr_rampdown}"
            )
        if self.init_parts not in ("gd", "g"):
            raise ValueError(
                f"TrainOptions.init_parts: expected 'gd' or 'g', got {self.init_parts!r}"
            )
        if self.d_warmup < 0:
            raise ValueError(f"TrainOptions.d_warmup: expected >= 0, got {self.d_warmup}")
        if not self.aux_weight >= 0:
            raise ValueError(f"TrainOptions.aux_weight: expected >= 0, got {self.aux_weight}")
        if self.aux_fake_class and not self.aux_weight > 0:
            raise ValueError("TrainOptions.aux_fake_class needs aux_weight > 0")
        if self.aux_weight > 0 and self.arch != "kinetic":
            raise ValueError("TrainOptions.aux_weight is for arch 'kinetic'")
        if not self.label_std >= 0:
            raise ValueError(f"TrainOptions.label_std: expected >= 0, got {self.label_std}")
        if not self.motion_weight >= 0:
            raise ValueError(f"TrainOptions.motion_weight: expected >= 0, got {self.motion_weight}")
        if self.motion_profiles and not self.motion_weight > 0:
            raise ValueError("TrainOptions.motion_profiles needs motion_weight > 0")
        if self.motion_spread and not (self.motion_weight > 0 and self.root_velocity):
            raise ValueError("TrainOptions.motion_spread needs motion_weight > 0 and root_velocity")
        if not self.path_mmd_weight >= 0:
            raise ValueError(
                f"TrainOptions.path_mmd_weight: expected >= 0, got {self.path_mmd_weight}"
            )
        if self.path_mmd_weight > 0 and not self.root_velocity:
            raise ValueError("TrainOptions.path_mmd_weight needs root_velocity (a bone output)")
        bone_terms = ("pose_mmd_weight", "turn_mmd_weight", "height_mmd_weight",
                      "flight_mmd_weight", "speed_mmd_weight", "limb_mmd_weight",
                      "timing_weight", "sink_weight")  # fmt: skip
        for name in bone_terms:
            weight = getattr(self, name)  # the terms of a bone output
            if not weight >= 0:
                raise ValueError(f"TrainOptions.{name}: expected >= 0, got {weight}")
            if weight > 0 and self.output != "bones":
                raise ValueError(f"TrainOptions.{name} is for output 'bones'")
        if self.critic_velocity and self.arch != "kinetic":
            raise ValueError("TrainOptions.critic_velocity is for arch 'kinetic'")
        if self.mirror_draws and self.output != "bones":
            raise ValueError("TrainOptions.mirror_draws is for output 'bones'")
        if self.root_headroom != 1.0 and self.output != "bones":
            raise ValueError("TrainOptions.root_headroom is for output 'bones'")
        if self.bone_weight < 0:
            raise ValueError(f"TrainOptions.bone_weight: expected >= 0, got {self.bone_weight}")

    def to_json(self) -> str:
        d = asdict(self)
        d["widths"], d["d_widths"] = list(self.widths), list(self.d_widths)
        d["smooth_taps"] = list(self.smooth_taps)
        return json.dumps(d, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> TrainOptions:
        d = json.loads(text)
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})
