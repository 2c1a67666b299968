"""Model and training configurations.

`shipped` is sized to train every stage on a small shared CPU in about an hour; `tiny` is what the test
suite trains on synthetic data in seconds.
"""

from __future__ import annotations

import ast
from dataclasses import asdict, dataclass, field, fields, is_dataclass, replace
from typing import Any

from flag_avatar.body.skeleton import NUM_BETAS, OBS_DIM

COND_DIM = OBS_DIM + 2 + NUM_BETAS  # observation, hand_visible, betas
JOINT_FEAT_DIM = 9  # LRA token features: 6D global rotation + position


@dataclass
class FlowConfig:
    blocks: int = 10
    hidden: int = 128
    layers: int = 2  # hidden layers in each coupling network
    actnorm: bool = True
    scale_bound: float = 2.0  # log-scale is bound * tanh(raw / bound): stable, still expressive
    # Eq. 5 / Fig. 3b: also supervise the sub-flows made of the k blocks at the latent end (weights
    # k / blocks), so the first k generative blocks already decode to a pose. Off in the shipped model:
    # with the mode loss it lost on validation (see the model card).
    intermediate: tuple[int, ...] = ()
    mask_seed: int = 1234
    # Shared condition encoder width (0 feeds the raw condition to every coupling). 128 here, in the
    # commercial-use and temporal sets; the default set's is 256 (`shipped`).
    context_hidden: int = 128
    # Its depth: layers cost only hidden^2 weights each, once, where width is paid again in every coupling.
    context_layers: int = 2
    dropout: float = 0.0  # inside the coupling networks


@dataclass
class LRAConfig:
    d_model: int = 64
    layers: int = 3
    heads: int = 4
    ff: int = 128
    groups: int = 8  # G categorical variables ...
    categories: int = 16  # ... with M classes each
    head_hidden: int = 128
    tau_start: float = 1.0  # Gumbel-softmax temperature, annealed over the LRA stage
    tau_end: float = 0.5
    log_sigma_min: float = -6.0
    log_sigma_max: float = 1.5


@dataclass
class TemporalConfig:
    # T: the condition sees the observations of the last `window` frames at `rate` Hz, frame t's
    # included and nothing after it. 1 is the per-frame model (no temporal encoder).
    window: int = 1
    rate: float = 30.0
    hidden: int = 64  # causal convolution width
    features: int = 32  # the encoder's output, appended to the flow's condition and fed to the LRA
    kernel: int = 3  # dilations double until the receptive field covers the window
    # Training windows as a headset delivers them: a share of them from trackers at 15 or 10 Hz,
    # slots dropped at random, history cut short as after a reset (all filled like the library does).
    aug_rate_p: float = 0.3
    aug_drop_p: float = 0.05
    aug_cold_p: float = 0.05


@dataclass
class TrainConfig:
    batch: int = 256
    flow_steps: int = 8000
    lra_steps: int = 3000
    vis_flow_steps: int = 0
    vis_lra_steps: int = 0
    flow_lr: float = 1e-3
    lra_lr: float = 5e-4
    finetune_lr_scale: float = 0.3
    weight_decay: float = 1e-5
    # Decay of an exponential moving average of each stage's trained weights (`model.average`), which
    # validation checks and the stage keeps in place of its last step's; 0: off.
    ema: float = 0.0
    warmup: int = 200
    grad_clip: float = 5.0
    eval_every: int = 1000  # one "epoch" of monitoring: val metrics, CSV flush, loss plot
    ckpt_every: int = 250
    val_frames: int = 2048
    curriculum_ramp: float = 0.6  # share of the LRA stage spent walking the masking curriculum
    hand_drop_p: float = 0.2  # visibility fine-tune: each hand hidden with this probability
    hand_drop_main_p: float = 0.15  # the same in the flow and LRA stages (0: both hands always visible)
    aug_mirror_p: float = 0.5  # share of each batch mirrored left/right (flag_avatar.data.augment)
    aug_betas_p: float = 0.3  # share re-posed on freshly sampled betas
    # Share of each batch given device-realistic input (train/device_augmentation.py: controller hold
    # errors, the viewer offset's residual, tracking noise, calibrated betas in the condition), and a
    # factor on the controllers scenario's magnitudes. 0: ideal input only.
    aug_device_p: float = 0.0
    aug_device_scale: float = 1.0
    # Parts of it: a factor on the hold errors alone (the library's IK puts the hands on the controllers
    # whatever the model does), the calibrated height's error (cm, standard deviation), and whether the
    # pose losses read the augmented rows' joints on the condition's body (FK of its betas) rather than
    # the true one, so the pose learns to put a calibrated body's joints where the true ones are.
    aug_hold_scale: float = 1.0
    aug_height_cm: float = 1.5
    aug_device_fk: bool = False
    # A training frame is drawn with weight (frames of its source)^-source_balance: 0 draws frames
    # uniformly (the largest source dominates), 1 draws sources uniformly. 0.5 won on validation.
    source_balance: float = 0.5
    # Flow stage: w_nll * NLL (per dimension, on poses with Gaussian dequantisation noise of std
    # pose_noise radians) + w_mode * pose loss of the mode f(z = 0; c), as ProHMR trains its flow.
    w_nll: float = 0.1
    w_mode: float = 1.0
    pose_noise: float = 0.05
    # Pose loss (flow mode and LRA decoding): local rotations + root-relative joints (m) + w_wrist *
    # head-relative wrists (m). 10 beat 3 on validation for the whole body, not only the wrists.
    w_wrist: float = 10.0
    # Weight of |grad_x log|det df/dx|| ^ 2 (per dimension) at the mode x = f(z = 0; c), on the first
    # `stationary_batch` frames of each batch: at the mode the base density's gradient is zero, so this
    # term alone decides whether the decoded pose is also a stationary point of the pose density, which a
    # fit in pose space (Eq. 9) starts from. Needs the mode loss (w_mode > 0); 0: off.
    w_stationary: float = 0.0
    stationary_batch: int = 64
    w_joints: float = 1.0  # of the root-relative joints (m); rotations are about 3x their size at start
    # Temporal models: weight of the speed (m/s) at which the head-relative joint error changes between
    # consecutive frames (`losses.error_speed`), the jitter the output adds to the motion. Above 0, every
    # batch is half frames t, half their frames t - 1, each pair augmented alike. 2 in the shipped
    # temporal set: it cut validation jitter from 4.3-4.4 to 3.3 m/s^2 (ground truth 3.0).
    w_speed: float = 0.0
    # ... and of the same speed of the feet alone (ankles and toes): with the head where it is tracked, how
    # fast a foot slides while the true one is planted. Needs the pairs of w_speed > 0.
    w_foot_speed: float = 0.0
    w_mjp: float = 1.0
    w_rec: float = 1.0
    w_lra_nll: float = 1.0  # lra_nll is already per dimension
    w_lra_mu: float = 0.1
    w_lra_pose: float = 1.0  # pose loss of f(mu_H; c)
    # False: the latent terms (NLL of z*, ||mu - z*||^2) do not move mu_H, only the decoded pose does.
    # z* is mostly unpredictable from three trackers (|z*| ~ 8), so pulling mu_H towards it moves the
    # decoding off the mode; sigma_H still learns how far z* lies from mu_H.
    lra_latent_trains_mu: bool = True


@dataclass
class Config:
    name: str = "shipped"
    flow: FlowConfig = field(default_factory=FlowConfig)
    lra: LRAConfig = field(default_factory=LRAConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    temporal: TemporalConfig = field(default_factory=TemporalConfig)

    def __post_init__(self) -> None:
        if self.train.w_foot_speed > 0 and not self.train.w_speed > 0:
            raise ValueError("train.w_foot_speed: the feet's error speed is taken on the pairs of "
                             "consecutive frames that train.w_speed > 0 draws")
        if self.train.w_speed > 0 and self.temporal.window <= 1:
            raise ValueError("train.w_speed: the error speed needs consecutive frames, a temporal model "
                             "(temporal.window > 1); a per-frame model takes train.w_speed=0")
        if self.train.w_stationary > 0 and self.train.w_mode <= 0:
            raise ValueError("train.w_stationary: the penalty is taken at the decoded mode, which only the "
                             "mode loss computes (train.w_mode > 0)")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> Config:
        return _build(Config, d)


def _build(cls: type, d: dict[str, Any]) -> Any:
    kwargs: dict[str, Any] = {}
    known = {f.name: f for f in fields(cls)}
    for key, value in d.items():
        if key not in known:
            raise ValueError(f"config: unknown field {cls.__name__}.{key}")
        default = known[key].default_factory() if callable(known[key].default_factory) else known[key].default
        if is_dataclass(default):
            kwargs[key] = _build(type(default), value)
        elif isinstance(default, tuple):
            kwargs[key] = tuple(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)


def shipped() -> Config:
    """The default set. Its condition encoder is 256 wide: over two seeds on validation 5.054 and 5.147 cm
    full body against 5.058 and 5.166 at 128, upper body 3.44 and 3.51 against 3.59 and 3.55."""
    return Config(flow=FlowConfig(context_hidden=256))


def tiny() -> Config:
    return Config(
        name="tiny",
        flow=FlowConfig(blocks=4, hidden=32, layers=1, intermediate=(2,), context_hidden=16),
        lra=LRAConfig(d_model=32, layers=1, heads=2, ff=64, groups=4, categories=8, head_hidden=32),
        train=TrainConfig(
            batch=32, flow_steps=30, lra_steps=30, vis_flow_steps=10, vis_lra_steps=10, warmup=5,
            eval_every=10, ckpt_every=10, val_frames=64,
        ),
    )


def shipped_intermediate() -> Config:
    """Ablation of Table 2: the shipped configuration with intermediate supervision (Eq. 5, Fig. 3b)."""
    base = shipped()
    return replace(base, name="shipped-intermediate", flow=replace(base.flow, intermediate=(5,)))


def nll_only() -> Config:
    """The shipped architecture trained as the paper does: flow NLL only, no mode loss, no noise."""
    base = shipped()
    return replace(base, name="nll-only", train=replace(base.train, w_nll=1.0, w_mode=0.0, pose_noise=0.0))


def temporal() -> Config:
    """The shipped model conditioned on a window of the last second of tracking (30 frames; 15 and 45
    were no better on validation), with NLL weight 0.3 (0.1 lost on validation once the condition
    holds the window), joint weight 10 (4.46 cm full body on validation against 4.54 at 5 and 4.63
    at 1), speed weight 2 and a weight average of decay 0.999 (two seeds: 4.49 cm mean and jitter 3.3
    m/s^2, against 4.55 and 4.4 without both), foot speed weight 1 (seeds 1 and 2: 4.45 cm mean, foot
    skating planted 2.88 cm/s, against 4.51 and 3.19 without). Validation every 500 steps."""
    return Config(name="temporal", train=TrainConfig(eval_every=500, w_nll=0.3, w_joints=10.0, w_speed=2.0,
                                                     w_foot_speed=1.0, ema=0.999),
                  temporal=TemporalConfig(window=30))


def tiny_temporal() -> Config:
    cfg = tiny()
    return Config(name="tiny-temporal", flow=cfg.flow, lra=cfg.lra, train=cfg.train,
                  temporal=TemporalConfig(window=6, hidden=16, features=8))


CONFIGS = {"shipped": shipped, "shipped-intermediate": shipped_intermediate, "nll-only": nll_only,
           "temporal": temporal, "tiny": tiny, "tiny-temporal": tiny_temporal}


def get_config(name: str, overrides: list[str] | tuple[str, ...] = ()) -> Config:
    """A named configuration, with `section.field=value` overrides (values as Python literals, e.g.
    `train.flow_steps=3000`, `flow.intermediate=()`), as used for sweeps."""
    if name not in CONFIGS:
        raise ValueError(f"--config: unknown configuration {name!r} (choose from {sorted(CONFIGS)})")
    d = CONFIGS[name]().to_dict()
    for item in overrides:
        key, sep, raw = item.partition("=")
        section, _, fname = key.strip().partition(".")
        if not sep or section not in ("flow", "lra", "train", "temporal") or fname not in d[section]:
            raise ValueError(f"--set {item!r}: expected flow|lra|train|temporal.<field>=<value> with a "
                             "known field")
        d[section][fname] = override_value(f"--set {item!r}", f"{section}.{fname}", raw, d[section][fname])
    return Config.from_dict(d)


def override_value(prefix: str, label: str, raw: str, old: Any) -> Any:
    """`raw`, a Python literal, as the type of the field `label` now holding `old`: a tuple from any
    sequence, a float from an int; a string field also takes a bare word. `prefix` starts the errors."""
    raw = raw.strip()
    try:
        value = ast.literal_eval(raw)
    except (ValueError, SyntaxError) as exc:
        if isinstance(old, str):
            return raw
        raise ValueError(f"{prefix}: {raw!r} is not a Python literal") from exc
    if isinstance(old, tuple):
        value = tuple(value)
    elif isinstance(old, float) and isinstance(value, int):
        value = float(value)
    if type(value) is not type(old):
        raise ValueError(f"{prefix}: {label} takes a {type(old).__name__}")
    return value
