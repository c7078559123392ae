"""The conditional WGAN-GP trainer (torch, CPU or CUDA).

Losses (Gulrajani et al. 2017, conditioned as in Kinetic-GAN):
``L_D = -E[D(x|y)] + E[D(G(z,y)|y)] + λ E[(|∇_x̂ D(x̂|y)|_2 - 1)^2]`` with per-sample
interpolates ``x̂ = a x + (1 - a) G(z,y)``, ``a ~ U(0,1)``, and the gradient norm taken over the
whole input ``(C, T, V)``; ``L_G = -E[D(G(z,y)|y)]`` every ``n_critic``-th D step. With
``bone_weight > 0`` (not in the paper) ``L_G`` gains ``bone_weight * L_bone`` (:mod:`.bones`);
the log's ``g_loss`` stays the adversarial part, ``bone`` is ``L_bone``. Also not in the paper,
both off by default: ``projection`` adds a class projection term to the critic's score
(:mod:`.projection`), ``aux_weight > 0`` an auxiliary classifier's cross-entropy to ``L_G``
(:mod:`.aux`; logged as ``aux_g``, the classifier's own loss on real batches as ``aux_d``), and
``motion_weight > 0`` per-class motion statistics matched to the real windows'
(:mod:`.motion_term`; logged as ``motion``), ``path_mmd_weight > 0`` a class-conditional MMD of
the root's path (:mod:`.class_mmd`; ``path``), ``pose_mmd_weight > 0`` one of the pose about
the pelvis (``pose``), ``turn_mmd_weight > 0`` one of the body's heading (``turn``),
``height_mmd_weight > 0`` one of the lowest joint's and the pelvis's height (``height``),
``flight_mmd_weight > 0`` one of those heights sorted over the window (``flight``),
``speed_mmd_weight > 0`` one of each joint's mean speed about the pelvis (``speed``),
``limb_mmd_weight > 0`` one of the wrists' and ankles' pace and swing (``limb``),
``timing_weight > 0`` a term against draws of a class that all move at
the same frames (:mod:`.timing_term`; ``timing``) and ``sink_weight > 0`` a floor under the
pelvis's height per class (:mod:`.sink_term`; ``sink``).

Speed (same maths as the authors' loop, less work):
- the fake batch for a D step is generated under ``no_grad`` (the authors back-propagate the D
  loss through G and throw those gradients away);
- when D has no batch-coupled layer (no BatchNorm), real and fake go through D as one batch;
- the penalty's first-order gradient is taken with respect to the interpolates only
  (``autograd.grad``), and the D loss and the penalty share one backward pass;
- D's parameters are frozen during the G step, so no D weight gradients are computed there;
- Kinetic-GAN's D is evaluated through :class:`.fast_critic.FastCritic` (the same function of the
  same parameters, computed only where the authors' block keeps its outputs).

Randomness: every draw (batches, z, noise, interpolation weights) comes from torch's global RNG,
seeded once and saved in each checkpoint, so a resumed run continues the same stream.
"""

from __future__ import annotations

import copy
import json
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..skeletons import skeleton_for_joints
from .options import TrainOptions
from .state import load_carry_forward, load_train_state, save_carry_forward, save_train_state

NON_FINITE = "non-finite loss"  # Trainer.run's reason when a loss became NaN or inf
# the losses the progress line shows, when the step has them
PROGRESS_KEYS = (
    "d_loss",
    "g_loss",
    "wdist",
    "gp",
    "bone",
    "aux_d",
    "aux_g",
    "motion",
    "path",
    "pose",
    "turn",
    "height",
    "flight",
    "speed",
    "limb",
    "sink",
    "timing",
)


def rampdown_factor(step: int, steps: int, rampdown: float) -> float:
    """The learning rate's factor at D step ``step`` of ``steps``: 1 until the last ``rampdown``
    fraction of the run, then a half cosine down to 0 at ``steps`` (StyleGAN's ramp-down, Karras
    et al. 2019). A function of the step counter alone, so a resumed run follows the same
    schedule."""
    if rampdown <= 0 or steps <= 0:
        return 1.0
    t = (step / steps - (1.0 - rampdown)) / rampdown
    return 0.5 + 0.5 * math.cos(math.pi * min(max(t, 0.0), 1.0))


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def load_dataset(path: str | Path, split: str = "train") -> dict:
    """The training arrays of an npz data set: x (N, C, T, V) float32, y (N,), metadata."""
    with np.load(path, allow_pickle=False) as z:
        missing = [k for k in ("x", "y", "class_names") if k not in z.files]
        if missing:
            raise ValueError(f"{path}: missing key(s) {missing} (have {sorted(z.files)})")
        x = z["x"].astype(np.float32)
        y = z["y"].astype(np.int64)
        sel = np.ones(len(x), bool)
        if split != "all" and "split" in z.files:
            sel = z["split"].astype(str) == split
        meta = {
            "class_names": [str(c) for c in z["class_names"]],
            "norm_min": z["norm_min"].tolist() if "norm_min" in z.files else None,
            "norm_max": z["norm_max"].tolist() if "norm_max" in z.files else None,
            "fps": float(np.asarray(z["fps"]).reshape(-1)[0]) if "fps" in z.files else 30.0,
        }
    if x.ndim != 4:
        raise ValueError(f"{path}: x must be (N, C, T, V), got shape {x.shape}")
    if not sel.any():
        raise ValueError(f"{path}: no windows in split {split!r}")
    return {"x": x[sel], "y": y[sel], **meta, "name": Path(path).stem}


def to_bone_space(data: dict, root_velocity: bool = False, root_clearance: bool = False) -> dict:
    """The data set in a bone-output model's space (``motion_head``): the canonical body (bone
    lengths, root mean and scale) measured on these windows, and ``x`` as root + unit bones."""
    from ..motion_head import canonical_body, joints_to_bones
    from ..normalisation import to_metres

    x = data["x"]
    if x.shape[1] != 3:
        raise ValueError(f"output 'bones' needs 3 coordinate channels, the data has {x.shape[1]}")
    parents = skeleton_for_joints(x.shape[3]).parents
    joints = to_metres(x, data["norm_min"], data["norm_max"])  # (N, T, V, 3) metres
    body = canonical_body(joints, parents, root_velocity, root_clearance)
    xb = joints_to_bones(joints, parents, body["root_mean"], body["root_scale"], root_velocity,
                         root_clearance)  # fmt: skip
    return {**data, "x": xb, "body": body}


def build_models(opts: TrainOptions, data: dict) -> tuple[nn.Module, nn.Module, str]:
    """G, D and the JSON of the config that rebuilds them (GeneratorConfig or CGANConfig)."""
    n, c, t, v = data["x"].shape
    k = len(data["class_names"])
    if opts.arch == "cgan":
        from .baselines import CGANConfig, CGANDiscriminator, CGANGenerator

        cfg = CGANConfig(n_classes=k, latent_dim=opts.latent_dim, channels=c, t_size=t, n_joints=v)
        return CGANGenerator(cfg), CGANDiscriminator(cfg), json.dumps(cfg.to_dict())
    from ..config import GeneratorConfig
    from ..torch_backend.networks import Discriminator, Generator

    norm_min, norm_max = data["norm_min"], data["norm_max"]
    if isinstance(norm_min, list) and len(norm_min) == 1:
        norm_min, norm_max = norm_min[0], norm_max[0]
    cfg = GeneratorConfig(
        n_classes=k,
        latent_dim=opts.latent_dim,
        t_size=t,
        mlp_dim=opts.mlp_dim,
        channels=c,
        skeleton=skeleton_for_joints(v).name,
        widths=opts.widths,
        d_widths=opts.d_widths,
        class_names=data["class_names"],
        fps=data["fps"],
        norm_min=norm_min,
        norm_max=norm_max,
        dataset=data.get("name", ""),
        output=opts.output,
        smooth_taps=opts.smooth_taps,
        mirror_draws=opts.mirror_draws,
        root_headroom=opts.root_headroom,
        **data.get("body", {}),
    )
    G = Generator(cfg)
    if opts.label_std > 0:  # the label's share of the mapping's input (TrainOptions.label_std)
        nn.init.normal_(G.label_emb.weight, std=opts.label_std)
    # with velocities the critic reads twice the channels (.critic_inputs)
    D = Discriminator(cfg, in_channels=2 * cfg.channels if opts.critic_velocity else None)
    return G, D, cfg.to_json()


def make_critic(D: nn.Module, arch: str):
    """The callable used for D in training: :class:`FastCritic` for Kinetic-GAN (same
    parameters and outputs, a third of the arithmetic), D itself otherwise."""
    if arch == "kinetic":
        from .fast_critic import FastCritic

        return FastCritic(D)
    return D


def _has_batchnorm(m: nn.Module) -> bool:
    return any(isinstance(x, nn.modules.batchnorm._BatchNorm) for x in m.modules())


def gradient_penalty(D, interp: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``E[(|∇_x̂ D(x̂|y)|_2 - 1)^2]`` over the whole input of each sample; differentiable."""
    interp = interp.requires_grad_(True)
    out = D(interp, y)
    (grad,) = torch.autograd.grad(out.sum(), interp, create_graph=True)
    return ((grad.flatten(1).norm(2, dim=1) - 1.0) ** 2).mean()


class Trainer:
    """Owns G, D, optimisers, data and the step counter; :meth:`run` trains to ``opts.steps``."""

    def __init__(
        self, opts: TrainOptions, resume: bool = False, log=print, data: dict | None = None
    ):
        """``data``: the arrays of :func:`load_dataset` held in memory (``opts.data`` is then
        not read), e.g. random windows for the step benchmark."""
        self.opts = opts
        self.log = log
        torch.set_num_threads(max(1, opts.threads))
        self.device = pick_device(opts.device)
        self.out = Path(opts.out)
        self.data = load_dataset(opts.data, opts.split) if data is None else data
        if opts.output == "bones":
            self.data = to_bone_space(self.data, opts.root_velocity, opts.root_clearance)
        torch.manual_seed(opts.seed)
        if self.device.type == "cuda":
            torch.cuda.manual_seed_all(opts.seed)
        self.G, self.D, self.model_config_json = build_models(opts, self.data)
        self.model_config = getattr(self.G, "cfg", None)  # GeneratorConfig (Kinetic-GAN)
        cf = self._init_from(opts) if opts.init_from else None
        self.G.to(self.device).train()
        self.D.to(self.device).train()
        self.G_ema = copy.deepcopy(self.G).eval() if opts.ema > 0 else None
        if self.G_ema is not None:
            if cf is not None and "G_ema" in cf:  # the average goes on from where it was
                self.G_ema.load_state_dict(cf["G_ema"])
            self.G_ema.requires_grad_(False)
        self.proj = self._projection(cf) if opts.projection else None
        betas = (opts.beta1, opts.beta2)
        self.aux = self._aux(cf, betas) if opts.aux_weight > 0 else None
        self.optG = torch.optim.Adam(self.G.parameters(), lr=opts.lr, betas=betas, eps=opts.eps)
        self.optD = torch.optim.Adam(
            self.critic_parameters(), lr=opts.lr, betas=betas, eps=opts.eps
        )
        self.critic = make_critic(self.D, opts.arch)
        if opts.critic_velocity:
            from .critic_inputs import VelocityCritic

            self.critic = VelocityCritic(self.critic)
        if self.proj is not None:
            from .projection import ProjectedCritic

            self.critic = ProjectedCritic(self.critic, self.proj)
        self.mirror = None  # mirrors half of every fake batch (TrainOptions.mirror_draws)
        if getattr(self.model_config, "mirror_draws", False):
            from .mirror import Mirror

            self.mirror = Mirror(self.model_config, self.device)
        self.joint_rf = not _has_batchnorm(self.D)
        self.x = torch.from_numpy(self.data["x"]).to(self.device)
        self.y = torch.from_numpy(self.data["y"]).to(self.device)
        counts = np.bincount(self.data["y"], minlength=len(self.data["class_names"]))
        w = (1.0 / counts[self.data["y"]]) if opts.balance else np.ones(len(self.data["y"]))
        self.weights = torch.from_numpy(w / w.sum()).to(self.device)
        self.bone_term = self._bone_term() if opts.bone_weight > 0 else None
        self.motion_term = self._motion_term() if opts.motion_weight > 0 else None
        self.path_term = self._path_term() if opts.path_mmd_weight > 0 else None
        self.pose_term = self._pose_term() if opts.pose_mmd_weight > 0 else None
        self.turn_term = self._turn_term() if opts.turn_mmd_weight > 0 else None
        self.height_term = self._height_term() if opts.height_mmd_weight > 0 else None
        self.flight_term = self._height_term(flight=True) if opts.flight_mmd_weight > 0 else None
        self.speed_term = self._speed_term() if opts.speed_mmd_weight > 0 else None
        self.limb_term = self._limb_term() if opts.limb_mmd_weight > 0 else None
        self.sink_term = self._sink_term() if opts.sink_weight > 0 else None
        self.timing_term = self._timing_term() if opts.timing_weight > 0 else None
        self.g_terms = self._g_terms()
        self.step = 0
        self.g_steps = 0
        self._elapsed_before = 0.0
        self._t_start = time.time()
        self._stop_reason = ""
        self.latent = opts.latent_dim
        if resume and (self.out / "last.pt").exists():
            self._resume(self.out / "last.pt")

    def _projection(self, cf: dict | None):
        from .projection import Projection

        proj = Projection(self.model_config.n_classes, self.D.fcn.in_features)
        if cf is not None and "proj" in cf:
            proj.load_state_dict(cf["proj"])
        return proj.to(self.device).train()

    def _aux(self, cf: dict | None, betas):
        from .aux import AuxClassifier

        c = self.model_config
        aux = AuxClassifier(c.n_classes, c.channels, c.skeleton, self.device, self.opts.lr, betas,
                            fake_class=self.opts.aux_fake_class)  # fmt: skip
        if cf is not None and "aux" in cf:
            aux.load_state_dict(cf["aux"], with_optimiser=False)
        return aux

    def critic_parameters(self) -> list:
        """What the critic's optimiser trains: D, and the projection term when there is one."""
        return list(self.D.parameters()) + (
            [] if self.proj is None else list(self.proj.parameters())
        )

    def _bone_term(self):
        from .bones import BoneLengthTerm

        sk = skeleton_for_joints(self.x.shape[3])
        d = self.data
        return BoneLengthTerm(self.x, sk.parents, d["norm_min"], d["norm_max"], sk.joint_names)

    def _motion_term(self):
        from .motion_term import MotionStatsTerm

        body = self.data.get("body") or {}
        velocity = bool(body.get("root_velocity"))
        return MotionStatsTerm(
            self.x, self.y, len(self.data["class_names"]),
            body["root_mean"] if velocity else None, body["root_scale"] if velocity else None,
            profiles=self.opts.motion_profiles, spread=self.opts.motion_spread,
        )  # fmt: skip

    def _path_term(self):
        from .class_mmd import PathMMDTerm

        body = self.data["body"]
        return PathMMDTerm(self.x, self.y, len(self.data["class_names"]), body["root_mean"],
                           body["root_scale"])  # fmt: skip

    def _pose_term(self, kind=None):
        """The pose MMD term, or ``kind``: another term on the pose's forward kinematics."""
        from .class_mmd import PoseMMDTerm

        parents = skeleton_for_joints(self.x.shape[3]).parents
        return (kind or PoseMMDTerm)(self.x, self.y, len(self.data["class_names"]), parents,
                                     self.data["body"]["bone_lengths"])  # fmt: skip

    def _speed_term(self):
        from .class_mmd import SpeedMMDTerm

        return self._pose_term(SpeedMMDTerm)  # the same inputs: the pose's FK, its speed

    def _limb_term(self):
        from .class_mmd import LimbMMDTerm

        sk = skeleton_for_joints(self.x.shape[3])
        joints = [sk.joint_names.index(n)
                  for n in ("WristLeft", "WristRight", "AnkleLeft", "AnkleRight")]  # fmt: skip
        return LimbMMDTerm(self.x, self.y, len(self.data["class_names"]), sk.parents,
                           self.data["body"]["bone_lengths"], joints)  # fmt: skip

    def _turn_term(self):
        from .class_mmd import TurnMMDTerm

        sk = skeleton_for_joints(self.x.shape[3])
        sides = tuple(sk.joint_names.index(n)
                      for n in ("HipLeft", "HipRight", "ShoulderLeft", "ShoulderRight"))  # fmt: skip
        return TurnMMDTerm(self.x, self.y, len(self.data["class_names"]), sk.parents,
                           self.data["body"]["bone_lengths"], sides)  # fmt: skip

    def _height_term(self, flight: bool = False):
        from .class_mmd import FlightMMDTerm, HeightMMDTerm

        body = self.data["body"]
        parents = skeleton_for_joints(self.x.shape[3]).parents
        term = FlightMMDTerm if flight else HeightMMDTerm
        return term(self.x, self.y, len(self.data["class_names"]), parents, body["bone_lengths"],
                    body["root_mean"], body["root_scale"], self.opts.root_clearance)  # fmt: skip

    def _timing_term(self):
        from .timing_term import TimingTerm

        parents = skeleton_for_joints(self.x.shape[3]).parents
        return TimingTerm(self.x, self.y, len(self.data["class_names"]), parents,
                          self.data["body"]["bone_lengths"])  # fmt: skip

    def _sink_term(self):
        from .sink_term import SinkTerm

        parents = skeleton_for_joints(self.x.shape[3]).parents
        return SinkTerm(self.x, self.y, len(self.data["class_names"]), parents,
                        self.data["body"]["bone_lengths"])  # fmt: skip

    # -- state --------------------------------------------------------------------------------

    def _init_from(self, opts: TrainOptions) -> dict:
        """Load G (and D unless ``init_parts == "g"``) from a carry-forward file."""
        cf = load_carry_forward(opts.init_from)
        parts = [("G", self.G)] + ([("D", self.D)] if "d" in opts.init_parts else [])
        for key, net in parts:
            state = cf[key]
            if key == "D" and opts.critic_velocity:
                from .critic_inputs import widen_critic_state

                state = widen_critic_state(state, net)
            try:
                net.load_state_dict(state)
            except RuntimeError as e:
                hint = " (a critic of another size: --init-parts g)" if key == "D" else ""
                raise ValueError(f"{opts.init_from}: its {key} does not fit{hint}: {e}") from e
        what = " and ".join(k for k, _ in parts)
        self.log(f"initialised {what} from {opts.init_from} (trained {cf['step']} steps there)")
        was = json.loads(cf.get("model_config_json") or "{}").get("root_headroom", 1.0)
        if self.model_config is not None and was != self.model_config.root_headroom:
            self.log(
                f"note: {opts.init_from} was trained with root headroom {was:g}, this run uses "
                f"{self.model_config.root_headroom:g} (--root-headroom): G's root slot starts "
                "changed"
            )
        return cf

    def elapsed(self) -> float:
        return self._elapsed_before + (time.time() - self._t_start)

    def _resume(self, path: Path) -> None:
        st = load_train_state(path)
        from ..config import GeneratorConfig

        same = st["model_config_json"] == self.model_config_json or (
            isinstance(self.model_config, GeneratorConfig)
            and GeneratorConfig.from_json(st["model_config_json"]) == self.model_config
        )  # fields added to the config since keep their defaults
        if not same or st["arch"] != self.opts.arch:
            raise ValueError(f"{path}: model configuration differs from the options given")
        velocity = bool(json.loads(st.get("options_json", "{}")).get("critic_velocity"))
        if velocity != self.opts.critic_velocity:
            which = "with" if velocity else "without"
            raise ValueError(f"{path}: a run {which} --critic-velocity; resume it the same way")
        self.G.load_state_dict(st["G"])
        self.D.load_state_dict(st["D"])
        if self.proj is not None:
            if "proj" not in st:
                raise ValueError(f"{path}: a run without --projection; resume it without")
            self.proj.load_state_dict(st["proj"])
        elif "proj" in st:
            raise ValueError(f"{path}: a run with --projection; resume it with --projection")
        if (self.aux is None) != ("aux" not in st):
            which = "with" if "aux" in st else "without"
            raise ValueError(f"{path}: a run {which} --aux-weight; resume it the same way")
        if self.aux is not None:
            self.aux.load_state_dict(st["aux"])
        if self.G_ema is not None:
            self.G_ema.load_state_dict(st.get("G_ema", st["G"]))
        self.optG.load_state_dict(st["optG"])
        self.optD.load_state_dict(st["optD"])
        torch.set_rng_state(st["rng_cpu"])
        if "rng_cuda" in st and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(st["rng_cuda"])
        self.step, self.g_steps = int(st["step"]), int(st["g_steps"])
        self._elapsed_before = float(st.get("elapsed", 0.0))
        self.log(f"resumed {path} at step {self.step}")

    def save(self) -> None:
        save_train_state(self.out / "last.pt", self)

    def export_weights(self) -> dict[str, torch.Tensor]:
        """The generator weights to export: the EMA copy when enabled, else G."""
        return (self.G_ema or self.G).state_dict()

    # -- one step -----------------------------------------------------------------------------

    def _batch(self) -> tuple[torch.Tensor, torch.Tensor]:
        idx = torch.multinomial(self.weights, self.opts.batch, replacement=True)
        return self.x[idx], self.y[idx]

    def fakes(self, z: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """``G(z, y)``, with half the draws mirrored when the model mirrors its draws."""
        return self._mirrored(self.G(z, y))

    def _mirrored(self, drawn: torch.Tensor) -> torch.Tensor:
        return drawn if self.mirror is None else self.mirror.random(drawn)

    def d_step(self) -> dict[str, float]:
        real, y = self._batch()
        b = real.shape[0]
        z = torch.randn(b, self.latent, device=self.device)
        with torch.no_grad():
            fake = self.fakes(z, y)
        a = torch.rand(b, 1, 1, 1, device=self.device)
        interp = torch.lerp(fake, real, a)  # a * real + (1 - a) * fake
        if self.joint_rf:
            out = self.critic(torch.cat([real, fake]), torch.cat([y, y]))
            d_real, d_fake = out[:b], out[b:]
        else:
            d_real, d_fake = self.critic(real, y), self.critic(fake, y)
        gp = gradient_penalty(self.critic, interp, y)
        wdist = d_real.mean() - d_fake.mean()
        loss = -wdist + self.opts.lambda_gp * gp
        self.optD.zero_grad(set_to_none=True)
        loss.backward()
        self.optD.step()
        rec = {"d_loss": loss.item(), "gp": gp.item(), "wdist": wdist.item()}
        if self.aux is not None:
            rec["aux_d"] = self.aux.train_step(real, y, fake)
            if self.aux.fake_class:  # how well it tells G's clips ("generated") apart
                rec["aux_f"] = self.aux.last_fake_loss
        return rec

    def g_labels(self) -> torch.Tensor:
        """The G step's labels ``(batch,)``: a batch's (``_batch``), or with ``g_class_pairs``
        every class twice (as many classes as the batch holds, picked at random) and the rest a
        batch's."""
        _, y = self._batch()
        if not self.opts.g_class_pairs:
            return y
        k = len(self.data["class_names"])
        pairs = torch.randperm(k, device=self.device)[: len(y) // 2].repeat(2)
        return torch.cat([pairs, y[len(pairs) :]])

    def g_step(self) -> dict[str, float]:
        y = self.g_labels()
        z = torch.randn(y.shape[0], self.latent, device=self.device)
        frozen = [self.D] + ([] if self.proj is None else [self.proj])
        for m in frozen:
            m.requires_grad_(False)
        try:
            drawn = self.G(z, y)
            fake = self._mirrored(drawn)
            loss = -self.critic(fake, y).mean()
            rec = {"g_loss": loss.item()}
            if self.aux is not None:
                ce = self.aux.generator_loss(fake, y)
                rec["aux_g"] = ce.item()
                loss = loss + self.opts.aux_weight * ce
            for key, term, weight, as_drawn in self.g_terms:
                value = term(drawn if as_drawn else fake, y)
                rec[key] = value.item()
                loss = loss + weight * value
            self.optG.zero_grad(set_to_none=True)
            loss.backward()
            self.optG.step()
        finally:
            for m in frozen:
                m.requires_grad_(True)
        if self.G_ema is not None:
            self._update_ema()
        self.g_steps += 1
        return rec

    def _g_terms(self) -> list:
        """``(log key, term(fake, y), weight, as_drawn)`` of every optional term of ``L_G`` in
        use. A term ``as_drawn`` sees G's draws before the mirror coin (``TrainOptions.
        mirror_draws``): the timing term, because mirroring half the draws hides a lock of the
        body's left-right motion (a step of the left foot at the same frames in every draw, and
        its mirror, a step of the right, cancel in the class's mean)."""
        o = self.opts
        terms = [
            ("bone", self.bone_term and (lambda f, y: self.bone_term(f)), o.bone_weight, False),
            ("motion", self.motion_term, o.motion_weight, False),
            ("path", self.path_term, o.path_mmd_weight, False),
            ("pose", self.pose_term, o.pose_mmd_weight, False),
            ("turn", self.turn_term, o.turn_mmd_weight, False),
            ("height", self.height_term, o.height_mmd_weight, False),
            ("flight", self.flight_term, o.flight_mmd_weight, False),
            ("speed", self.speed_term, o.speed_mmd_weight, False),
            ("limb", self.limb_term, o.limb_mmd_weight, False),
            ("sink", self.sink_term, o.sink_weight, False),
            ("timing", self.timing_term, o.timing_weight, True),
        ]
        return [term for term in terms if term[1] is not None]

    @torch.no_grad()
    def _update_ema(self) -> None:
        beta = self.opts.ema
        for pe, p in zip(self.G_ema.parameters(), self.G.parameters()):
            pe.lerp_(p, 1.0 - beta)
        for be, b in zip(self.G_ema.buffers(), self.G.buffers()):
            be.copy_(b)

    def train_step(self) -> dict[str, float]:
        lr = None
        if self.opts.lr_rampdown > 0:  # else the optimisers keep the rate they were built with
            o = self.opts
            lr = o.lr * rampdown_factor(self.step, o.steps, o.lr_rampdown)
            for opt in (self.optD, self.optG):
                for group in opt.param_groups:
                    group["lr"] = lr
        rec = self.d_step()
        if lr is not None:
            rec["lr"] = lr
        self.step += 1
        if self.step % self.opts.n_critic == 0 and self.step > self.opts.d_warmup:
            rec.update(self.g_step())
        return rec

    # -- the loop -----------------------------------------------------------------------------

    def _install_signals(self):
        def handler(signum, _frame):
            self._stop_reason = signal.Signals(signum).name

        old = {}
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                old[s] = signal.signal(s, handler)
            except ValueError:  # not the main thread
                pass
        return old

    def run(self, steps: int | None = None, progress: bool = True) -> str:
        """Train until ``steps`` total D steps (default ``opts.steps``), a signal or the time
        limit; checkpoint on the way out. Returns why it stopped."""
        from .plots import write_run_pngs

        target = self.opts.steps if steps is None else steps
        self.out.mkdir(parents=True, exist_ok=True)
        logf = self.out / "log.jsonl"
        _truncate_log(logf, self.step)
        old = self._install_signals()
        acc: dict[str, list[float]] = {}
        t_run = time.time()
        step0 = self.step
        bar = _Progress(target, enabled=progress)
        reason = "done"
        try:
            with open(logf, "a", encoding="utf-8") as lf:
                while self.step < target:
                    rec = self.train_step()
                    bad = {k: v for k, v in rec.items() if not math.isfinite(v)}
                    if bad:  # the weights are spoilt: stop, and keep the last checkpoint
                        reason = NON_FINITE
                        self.log(
                            f"step {self.step}: non-finite "
                            + ", ".join(f"{k} = {v}" for k, v in bad.items())
                            + "; stopping without saving, so "
                            + f"{self.out / 'last.pt'} keeps the last good checkpoint"
                            + ("" if (self.out / "last.pt").exists() else " (none written yet)")
                        )
                        break
                    for k, v in rec.items():
                        acc.setdefault(k, []).append(v)
                    rate = (self.step - step0) / max(time.time() - t_run, 1e-9)
                    if self.step % self.opts.log_every == 0 or self.step == target:
                        line = {k: float(np.mean(v)) for k, v in acc.items()}
                        line.update(step=self.step, g_steps=self.g_steps, time=self.elapsed())
                        lf.write(json.dumps(line) + "\n")
                        lf.flush()
                        bar.update(self.step, line, rate)
                        acc = {}
                    if self.step % self.opts.ckpt_every == 0:
                        self.save()
                    if self.opts.sample_every and self.step % self.opts.sample_every == 0:
                        write_run_pngs(self)
                    if self._stop_reason:
                        reason = self._stop_reason
                        break
                    lim = self.opts.time_limit
                    if lim and time.time() - self._t_start > lim:
                        reason = "time limit"
                        break
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            if reason != NON_FINITE:
                self.save()
            bar.close()
        if reason == NON_FINITE:
            return reason
        if self.opts.sample_every:
            write_run_pngs(self)
        self.log(f"stopped at step {self.step} ({reason}); checkpoint {self.out / 'last.pt'}")
        return reason

    def carry_forward(self, path: str | Path) -> None:
        save_carry_forward(path, self)


def _truncate_log(path: Path, step: int) -> None:
    """Drop log lines past ``step`` (left by a run that died after its last checkpoint)."""
    if not path.exists():
        return
    keep = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            if json.loads(line).get("step", 0) <= step:
                keep.append(line)
        except json.JSONDecodeError:
            continue
    path.write_text("".join(k + "\n" for k in keep), encoding="utf-8")


class _Progress:
    """A one-line progress bar on a terminal; plain lines every ~30 s otherwise (log files)."""

    def __init__(self, total: int, enabled: bool = True):
        self.total, self.enabled = total, enabled
        self.tty = sys.stderr.isatty()
        self.last = 0.0

    def update(self, step: int, rec: dict, rate: float) -> None:
        if not self.enabled:
            return
        now = time.time()
        if not self.tty and now - self.last < 30 and step < self.total:
            return
        self.last = now
        frac = step / max(self.total, 1)
        eta = (self.total - step) / rate if rate > 0 else math.inf
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        losses = " ".join(f"{k} {rec[k]:+.3f}" for k in PROGRESS_KEYS if k in rec)
        msg = f"[{bar}] {step}/{self.total} {rate:.2f} it/s eta {eta / 60:.1f} min {losses}"
        if self.tty:
            sys.stderr.write("\r" + msg)
        else:
            sys.stderr.write(msg + "\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")
