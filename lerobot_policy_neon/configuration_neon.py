"""NeonConfig: the `neon` policy type for `lerobot-train --policy.type=neon`."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.configs.types import FeatureType
from lerobot.optim import AdamWConfig
from lerobot.optim.schedulers import CosineDecayWithWarmupSchedulerConfig
from lerobot.policies.rtc.configuration_rtc import RTCConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from .cpu_precision import warn_if_cpu_autocast_is_emulated
from .g1.embodiment import CONTROL_MODES

HEAD_TYPES = ("golf", "flow")
ACTION_SPACES = ("joint", "relative_eef")
CONDITIONING = ("xattn", "pool")
BACKBONE_FAMILIES = ("torchvision", "qwen2_5_vl", "qwen3_vl", "qwen2_5_omni", "smolvlm")
QUANTIZATION = ("4bit", "8bit")
ATTENTION = ("eager", "sdpa", "flash_attention_2")
BACKBONE_DTYPES = ("float32", "bfloat16", "float16")


def _choice(field_name: str, value, allowed) -> None:
    if value not in allowed:
        raise ValueError(f"NeonConfig.{field_name}={value!r} is not allowed; expected one of {list(allowed)}")


def _positive(field_name: str, value) -> None:
    if not isinstance(value, int) or value < 1:
        raise ValueError(f"NeonConfig.{field_name}={value!r} must be a positive integer")


@PreTrainedConfig.register_subclass("neon")
@dataclass
class NeonConfig(PreTrainedConfig):
    """Frozen video/vision-language backbone + small trainable action decoder for the Unitree G1.

    `backbone` names the foundation model: a Hub id or local path for transformers families
    (`Qwen/Qwen2.5-VL-3B-Instruct`), `torchvision:<arch>` for the CPU/edge CNN family
    (`torchvision:mobilenet_v2_s16`, the default: MobileNetV2 cut at stride 16), or
    `tiny:<family>` for a random-initialised twin built in code (`tiny:qwen2_5_vl`,
    `tiny:torchvision`) that needs no download.
    """

    # Backbone.
    backbone: str = "torchvision:mobilenet_v2_s16"
    backbone_family: str | None = None  # None: detected from `backbone` (its checkpoint config)
    backbone_revision: str | None = None
    # Sentence encoder for families without a language model (torchvision); "tiny:bert" for tests.
    text_encoder: str = "sentence-transformers/all-MiniLM-L6-v2"
    # How those families hear the instruction: one token per word piece (True) or one pooled
    # sentence vector (False); and how the decoder is conditioned on it after the frozen backbone
    # (model/fusion.py: "none" or a "+"-joined subset of "query", "film", "xattn"). Video language
    # models fuse words and pixels themselves and ignore both.
    text_tokens: bool = True
    language_fusion: str = "query+film"
    # With word-piece tokens: also give the decoder the instruction's sentence vector (the encoder's
    # own sentence embedding, the normalised mean of its word-piece states) as one more token; and
    # in training hide a sample's word pieces with probability `hide_words_prob`, leaving the
    # sentence token alone, so the decoder also learns to act from the sentence's meaning.
    sentence_token: bool = False
    hide_words_prob: float = 0.0
    # Training: the probability that a sample's instruction is swapped for another phrasing of the
    # same meaning (data/phrasings.py); `paraphrases` is filled from the dataset at training time.
    paraphrase_prob: float = 0.5
    paraphrases: dict[str, list[str]] = field(default_factory=dict)
    # Training: weight of the instruction-contrast loss (model/contrast.py). Each sample is also
    # decoded with another sample's instruction (not a phrasing of the same meaning), and the loss
    # with the wrong words must exceed the loss with the right ones by `language_contrast_margin`
    # (normalised action units). It makes the words matter on frames where the motion under way
    # would otherwise say enough. 0 disables it (one decoder pass per step instead of two).
    language_contrast: float = 0.0
    language_contrast_margin: float = 0.5
    # None: the one wrong instruction above (the batch's next sample's). k: each sample against up
    # to k other meanings present in its batch, the hinges averaged (k + 1 decoder passes).
    language_contrast_negatives: int | None = None
    pretrained_backbone_weights: bool = True  # torchvision ImageNet weights (from TORCH_HOME)
    select_layer: int | None = None  # decoder layer whose hidden states are used; None = family default
    freeze_backbone: bool = True
    backbone_dtype: str = "float32"
    # "language": hidden states of decoder layer `select_layer`; "vision": the vision tower's output
    # (projected to the LM width) + the instruction's token embeddings, no decoder layer at all.
    backbone_features: str = "language"
    # Loading a big checkpoint (transformers families): accelerate device map ("auto", "cuda:0"),
    # bitsandbytes quantisation ("4bit" / "8bit"), attention kernel ("sdpa", "flash_attention_2").
    backbone_device_map: str | None = None
    backbone_quantization: str | None = None
    backbone_attn_implementation: str | None = None
    # Narration (model/narration.py; VLM families): the whole frozen model the backbone was cut from
    # is kept (its weights shared with the backbone) so it can say in one sentence what the robot is
    # about to do, greedy, at most `narration_max_tokens`. `speech` (Qwen2.5-Omni only) also loads
    # the talker and token-to-wave decoder and speaks it as `speaker` (None: the model's default),
    # at most `speech_max_tokens` codec tokens (50 per second); speech turns narration on.
    narrate: bool = False
    speech: bool = False
    narration_max_tokens: int = 40
    speech_max_tokens: int = 1000
    speaker: str | None = None

    # Temporal window: frames t - (n_obs_frames - 1) * frame_stride ... t, every `frame_stride`.
    n_obs_frames: int = 4
    frame_stride: int = 1
    image_size: int = 224  # frames are resized to image_size x image_size before the backbone
    video_fps: float = 10.0  # frame rate of the window as fed (dataset fps / frame_stride): video timestamps
    token_pool: int = 1  # CNN family: average-pool the feature map k x k (k^2 fewer tokens per frame)
    camera_keys: list[str] | None = None  # None: every visual input feature

    # Actions.
    control_mode: str = "arms_only"
    chunk_size: int = 16
    n_action_steps: int = 16
    # lerobot-train samples no training frame from the last N of each episode (LeRobot's
    # EpisodeAwareSampler; its diffusion policy uses it too). With 16-step chunks executed whole, a
    # short episode is decided at its first frames, where only the words say what to do; later
    # frames can copy the motion already under way, and outnumber them ~10 to 1 (docs/suite.md).
    drop_n_last_frames: int = 0

    # Decoder: "golf" (the "Parameter Golf v2" regression head) or "flow" (flow-matching DiT head).
    head_type: str = "golf"
    conditioning: str = "xattn"  # xattn: chunk queries cross-attend to tokens; pool: attention pooling
    hidden_dim: int = 512
    n_blocks: int = 3
    mlp_ratio: int = 2
    n_heads: int = 8
    n_xattn_layers: int = 1
    softcap: float = 5.0  # c in c * tanh(x / c) on the (normalised) action output; 0 disables
    dropout: float = 0.0
    # Flow head: DiT layers, Euler steps at inference, Beta(a, b) training times, fixed sampling seed.
    flow_layers: int = 2
    flow_steps: int = 4
    flow_time_beta: tuple[float, float] = (1.5, 1.0)
    noise_seed: int | None = None  # None: fresh noise per chunk; an int: the same noise every chunk
    # torch.compile the head's per-call network (golf: its forward; flow: its velocity field) with
    # static shapes: the first call per batch size compiles (seconds; a C++ compiler on CPU).
    compile_head: bool = False
    # Real-time chunking (LeRobot's RTCConfig; `lerobot-rollout --inference.type=rtc` sets it).
    rtc_config: RTCConfig | None = None

    # Train from a frozen-backbone feature cache (`neon cache-features`); live frames at inference.
    feature_cache: str | None = None

    # Optional modalities, one memory token each (model/modalities.py): `observation.eef_state` (14:
    # both hands' xyz + wxyz in the pelvis frame) and `observation.lidar` (N x 4 points, all-zero rows
    # are padding). A missing or dropped modality uses a learned "absent" token; one named in
    # `required_modalities` is an error when missing.
    use_eef_state: bool = False
    use_lidar: bool = False
    use_audio: bool = False
    eef_dropout: float = 0.1  # training: probability a sample's modality is replaced by its absent token
    lidar_dropout: float = 0.1
    lidar_range_m: float = 5.0  # coordinates are divided by this before the point MLP
    required_modalities: list[str] = field(default_factory=list)  # of eef_state, lidar, audio
    # Audio for families without native audio (Qwen2.5-Omni hears through its own tower): a frozen
    # Whisper encoder ("tiny:whisper" for tests) over `observation.audio` (16 kHz mono window).
    audio_encoder: str = "openai/whisper-tiny"
    audio_output: str = "pooled"  # pooled: one token; tokens: `audio_tokens` tokens in time order
    audio_tokens: int = 8

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,  # the backbone applies its own image normalisation
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )

    # Relative actions, as LeRobot's pi05 names them (action - state on every non-excluded dim).
    use_relative_actions: bool = False
    relative_exclude_joints: list[str] = field(default_factory=lambda: ["loco."])
    action_feature_names: list[str] | None = None
    # "joint": the dataset's joint targets. "relative_eef": each hand's pose change relative to its
    # previous pose (FK), back to joint targets through IK (processor_eef.py); statistics from
    # `neon data eef-stats <dataset root>`.
    action_space: str = "joint"

    # Neon's training recipe: AdamW with beta1 0.85, tight gradient clipping, warmup + cosine decay.
    optimizer_lr: float = 3e-4
    optimizer_betas: tuple[float, float] = (0.85, 0.99)
    optimizer_eps: float = 1e-8
    optimizer_weight_decay: float = 1e-2
    optimizer_grad_clip_norm: float = 0.3
    scheduler_warmup_steps: int = 500
    scheduler_decay_steps: int = 30_000
    scheduler_decay_lr: float = 3e-6

    def __post_init__(self):
        super().__post_init__()
        warn_if_cpu_autocast_is_emulated(self.use_amp, self.device)
        _choice("control_mode", self.control_mode, CONTROL_MODES)
        _choice("head_type", self.head_type, HEAD_TYPES)
        _choice("conditioning", self.conditioning, CONDITIONING)
        _choice("backbone_dtype", self.backbone_dtype, BACKBONE_DTYPES)
        enabled = {"eef_state": self.use_eef_state, "lidar": self.use_lidar, "audio": self.use_audio}
        for m in self.required_modalities:
            if m not in enabled:
                raise ValueError(f"NeonConfig.required_modalities: {m!r} is not one of {list(enabled)}")
            if not enabled[m]:
                raise ValueError(f"NeonConfig.required_modalities names {m!r}, but use_{m}=False")
        for name in ("eef_dropout", "lidar_dropout"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"NeonConfig.{name}={getattr(self, name)} must be in [0, 1)")
        _choice("audio_output", self.audio_output, ("pooled", "tokens"))
        from .model.fusion import parse_fusion

        parse_fusion(self.language_fusion)
        if self.drop_n_last_frames < 0:
            raise ValueError(f"NeonConfig.drop_n_last_frames={self.drop_n_last_frames} must be >= 0")
        if self.language_contrast < 0 or self.language_contrast_margin <= 0:
            raise ValueError(
                f"NeonConfig.language_contrast={self.language_contrast} must be >= 0 and "
                f"language_contrast_margin={self.language_contrast_margin} > 0"
            )
        if self.language_contrast_negatives is not None and self.language_contrast_negatives < 1:
            raise ValueError(
                f"NeonConfig.language_contrast_negatives={self.language_contrast_negatives} must be "
                "None (the batch's next instruction) or >= 1 (wrong meanings per sample)"
            )
        if not 0.0 <= self.hide_words_prob < 1.0:
            raise ValueError(f"NeonConfig.hide_words_prob={self.hide_words_prob} must be in [0, 1)")
        if self.hide_words_prob > 0 and not (self.sentence_token and self.text_tokens):
            raise ValueError(
                f"NeonConfig.hide_words_prob={self.hide_words_prob} needs sentence_token=True and "
                "text_tokens=True: the sentence token is what a sample with its words hidden still hears"
            )
        if not 0.0 <= self.paraphrase_prob <= 1.0:
            raise ValueError(f"NeonConfig.paraphrase_prob={self.paraphrase_prob} must be in [0, 1]")
        _choice("backbone_features", self.backbone_features, ("language", "vision"))
        if self.backbone_quantization is not None:
            _choice("backbone_quantization", self.backbone_quantization, QUANTIZATION)
        if self.backbone_attn_implementation is not None:
            _choice("backbone_attn_implementation", self.backbone_attn_implementation, ATTENTION)
        if self.video_fps <= 0:
            raise ValueError(f"NeonConfig.video_fps={self.video_fps} must be > 0")
        if self.backbone_family is not None:
            _choice("backbone_family", self.backbone_family, BACKBONE_FAMILIES)
        for name in (
            "n_obs_frames",
            "frame_stride",
            "image_size",
            "chunk_size",
            "n_action_steps",
            "hidden_dim",
            "n_blocks",
            "mlp_ratio",
            "n_heads",
            "n_xattn_layers",
            "token_pool",
            "flow_layers",
            "audio_tokens",
            "flow_steps",
            "narration_max_tokens",
            "speech_max_tokens",
        ):
            _positive(name, getattr(self, name))
        self.narrate = self.narrate or self.speech
        if self.n_action_steps > self.chunk_size:
            raise ValueError(
                f"NeonConfig.n_action_steps={self.n_action_steps} must be <= chunk_size={self.chunk_size}"
            )
        if self.hidden_dim % self.n_heads:
            raise ValueError(
                f"NeonConfig.hidden_dim={self.hidden_dim} must be divisible by n_heads={self.n_heads}"
            )
        if self.softcap < 0:
            raise ValueError(f"NeonConfig.softcap={self.softcap} must be >= 0 (0 disables the cap)")
        if not self.freeze_backbone:
            raise ValueError(
                "NeonConfig.freeze_backbone=False is not supported yet: Neon trains only the decoder "
                "on a frozen backbone (fine-tuning the backbone is future work)"
            )
        if self.action_feature_names is None:
            self.action_feature_names = list(CONTROL_MODES[self.control_mode])
        _choice("action_space", self.action_space, ACTION_SPACES)
        if self.action_space == "relative_eef" and self.use_relative_actions:
            raise ValueError(
                "NeonConfig.action_space='relative_eef' is already relative: set use_relative_actions=False"
            )

    @property
    def action_names(self) -> tuple[str, ...]:
        return CONTROL_MODES[self.control_mode]

    @property
    def model_action_names(self) -> list[str]:
        """The columns the decoder predicts: the joint layout, or its relative-EE counterpart."""
        if self.action_space == "relative_eef":
            from .g1.relative_eef import relative_eef_names

            return relative_eef_names(self.action_names)
        return list(self.action_names)

    @property
    def action_dim(self) -> int:
        return len(self.model_action_names)

    @property
    def observation_delta_indices(self) -> list[int]:
        # 0.6.1 applies these to every observation.* key; the policy uses the last state row.
        return [-(self.n_obs_frames - 1 - i) * self.frame_stride for i in range(self.n_obs_frames)]

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None

    @property
    def cameras(self) -> list[str]:
        return list(self.camera_keys) if self.camera_keys else sorted(self.image_features)

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            betas=self.optimizer_betas,
            eps=self.optimizer_eps,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> CosineDecayWithWarmupSchedulerConfig:
        return CosineDecayWithWarmupSchedulerConfig(
            num_warmup_steps=self.scheduler_warmup_steps,
            num_decay_steps=self.scheduler_decay_steps,
            peak_lr=self.optimizer_lr,
            decay_lr=self.scheduler_decay_lr,
        )

    def validate_features(self) -> None:
        if not self.image_features:
            raise ValueError(
                "Neon needs at least one camera: no VISUAL input feature (observation.images.*) found"
            )
        missing = [k for k in self.cameras if k not in self.image_features]
        if missing:
            raise ValueError(
                f"NeonConfig.camera_keys names {missing}, which are not input features; "
                f"available cameras: {sorted(self.image_features)}"
            )
        state = self.input_features.get(OBS_STATE)
        if state is None or state.type is not FeatureType.STATE:
            raise ValueError(f"Neon needs the proprioceptive state feature {OBS_STATE!r} among the inputs")
        action = self.output_features.get(ACTION)
        if action is None:
            raise ValueError(f"Neon needs the {ACTION!r} output feature")
        if action.shape[-1] != len(self.action_names):
            raise ValueError(
                f"control_mode={self.control_mode!r} has {len(self.action_names)} action dims "
                f"({list(self.action_names)}), but the dataset's {ACTION!r} has shape {tuple(action.shape)}"
            )
