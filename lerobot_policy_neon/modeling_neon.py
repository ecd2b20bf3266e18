"""NeonPolicy: frozen backbone -> token projection + proprio encoder -> action head -> 16-step chunk.

LeRobot's policy API (batch parsing, frame window, action queue, RTC, checkpoints, Hub card) over
`NeonNetwork` (model/network.py), which holds every network, as LeRobot's ACTPolicy holds ACT."""

from __future__ import annotations

import logging
from collections import deque
from pathlib import Path

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.policies.rtc.modeling_rtc import RTCProcessor
from lerobot.utils.constants import ACTION, OBS_STATE
from lerobot.utils.device_utils import resolve_safetensors_device
from torch import Tensor, nn

from .configuration_neon import NeonConfig
from .feature_keys import OBS_AUDIO
from .model.backbones import has_pretrained_source
from .model.backbones.base import resize_frames
from .model.contrast import contrast_hinge, other_meanings, wrong_instructions
from .model.frame_window import FrameWindow
from .model.narration import Narration
from .model.network import SAVED_PROCESSOR_DIR, NeonNetwork, family

TASK = "task"


class NeonPolicy(PreTrainedPolicy):
    config_class = NeonConfig
    name = "neon"

    def __init__(self, config: NeonConfig, dataset_stats=None, dataset_meta=None, **kwargs):
        super().__init__(config)
        self.cache = _open_cache(config)
        config.validate_features()
        if dataset_meta is not None:
            _check_action_names(config, dataset_meta)
            _fit_drop_to_episodes(config, dataset_meta)
            if config.paraphrase_prob > 0 and not config.paraphrases and dataset_meta.root is not None:
                from .data.phrasings import phrasing_groups

                config.paraphrases = phrasing_groups(dataset_meta.root)
        self.config = config
        self.state_dim = config.input_features[OBS_STATE].shape[-1]
        # With a cache, a backbone rebuildable from its public source is only built when live frames
        # arrive (eval, serving); a random twin is built now, since its weights go into the checkpoint.
        lazy = self.cache is not None and has_pretrained_source(config)
        self.model = NeonNetwork(config, self.state_dim, self.cache.hidden_size if lazy else None)
        self.init_rtc_processor()
        self.reset()

    # ----------------------------------------------------------------- LeRobot policy API
    def supports_rtc(self) -> bool:
        """Flow head: LeRobot's RTC guidance; golf head: prefix blending (see model/rtc.py)."""
        return True

    def init_rtc_processor(self) -> None:
        """(Re)build the RTC processor from `config.rtc_config`; lerobot-rollout calls this."""
        cfg = self.config.rtc_config
        self.rtc_processor = RTCProcessor(cfg) if cfg is not None else None
        self.model.head.rtc_processor = self.rtc_processor

    def get_optim_params(self) -> list[nn.Parameter]:
        return [p for p in self.parameters() if p.requires_grad]

    def reset(self) -> None:
        self._action_queue: deque[Tensor] = deque(maxlen=self.config.n_action_steps)
        self._frames = FrameWindow(self.config.n_obs_frames, self.config.frame_stride)
        self.model.frame_memo.clear()

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict]:
        (memory, mask, cond), rephrase = self._inputs_and_rephrase(batch)
        if ACTION not in batch:
            raise KeyError(f"batch has no {ACTION!r}: training needs the action chunk")
        targets = (batch[ACTION], batch.get("action_is_pad"), batch.get("action_mask"))
        # action_mask: a data soup's per-column validity (soup/build.py)
        per_sample = self.model.head.loss(memory, mask, cond, *targets)
        info = {"mse": per_sample.detach().mean().item()}
        if self.training and self.config.language_contrast > 0:
            hinge = self._instruction_contrast(batch, per_sample, targets, rephrase)
            info["contrast"] = hinge.detach().mean().item()
            per_sample = per_sample + self.config.language_contrast * hinge
        loss = per_sample.mean() if reduction == "mean" else per_sample
        return loss, info

    def _instruction_contrast(self, batch: dict, right: Tensor, targets: tuple, rephrase) -> Tensor:
        """The margin loss of model/contrast.py: the same samples decoded with wrong instructions
        (`rephrase`: the head's inputs for other instructions on the same frames)."""
        _, text = self._state_and_text(batch)
        k, margin = self.config.language_contrast_negatives, self.config.language_contrast_margin
        if k is None:
            rounds, differs = wrong_instructions(text, self.config.paraphrases)
            rounds = [rounds] if differs.any() else []
        else:
            rounds, differs = (
                other_meanings(text, self.config.paraphrases, k),
                torch.ones(len(text), dtype=torch.bool),
            )
        hinges = []
        for wrong_text in rounds:
            memory, mask, cond = rephrase(wrong_text)
            wrong = self.model.head.loss(memory, mask, cond, *targets)
            hinges.append(contrast_hinge(right, wrong, differs, margin))
        # the mean over a sample's wrong meanings (one round: the hinge itself)
        return torch.stack(hinges).mean(0) if hinges else torch.zeros_like(right)

    @torch.no_grad()
    def predict_action_chunk(
        self,
        batch: dict[str, Tensor],
        noise: Tensor | None = None,
        inference_delay: int | None = None,
        prev_chunk_left_over: Tensor | None = None,
        execution_horizon: int | None = None,
        **kwargs,
    ) -> Tensor:
        """(B, chunk_size, action_dim) in normalised action space (the postprocessor unnormalises).

        With `prev_chunk_left_over` (the previous chunk's unexecuted steps, normalised) and
        `inference_delay` (steps that execute while this call runs), the new chunk continues the
        old one: real-time chunking."""
        memory, mask, cond = self.decoder_inputs(batch, live=self._is_live(batch))
        return self.model.sample(
            memory,
            mask,
            cond,
            noise=noise,
            inference_delay=inference_delay,
            prev_chunk_left_over=prev_chunk_left_over,
            execution_horizon=execution_horizon,
        )

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        frames, state, text = self._inputs(batch, live=True)  # every call feeds the frame history
        if not self._action_queue:
            memory, mask, cond = self._from_frames(frames, state, text, batch)
            chunk = self.model.sample(memory, mask, cond)[:, : self.config.n_action_steps]
            self._action_queue.extend(chunk.transpose(0, 1))
        return self._action_queue.popleft()

    @torch.no_grad()
    def narrate(self, batch: dict[str, Tensor], speech: bool = False) -> Narration:
        """One sentence on what the robot is about to do, for the batch's first sample, from the
        frozen model the backbone was cut from (model/narration.py); `speech` also speaks it
        (Qwen2.5-Omni loaded with speech=True). A single live frame is narrated with the window
        `select_action` keeps (the frame repeated before it has one). Actions are not touched."""
        if not self.config.narrate:
            raise ValueError(
                "this policy was built with narrate=False: load it with narrate=True (VLM families; "
                "`neon serve --narrate`, or NeonConfig.narrate)"
            )
        self.model._ensure_backbone()
        _, text = self._state_and_text(batch)
        if self._is_live(batch) and len(self._frames):
            frames = torch.stack(self._frames.picked(), dim=1)
        elif self._is_live(batch):
            frame = torch.stack(
                [resize_frames(batch[k], self.config.image_size) for k in self.config.cameras], 1
            )
            frames = frame[:, None].expand(-1, self.config.n_obs_frames, *frame.shape[1:])
        else:
            frames = self._inputs(batch, live=False)[0]
        audio = self._audio(batch) if self.model.native_audio else None
        narrator = self.model.backbone.narrator
        return narrator.narrate(frames[:1], text[0], None if audio is None else audio[:1], speech=speech)

    def decoder_inputs(self, batch: dict[str, Tensor], live: bool = False) -> tuple[Tensor, Tensor, Tensor]:
        """What the head decodes from: memory tokens (B, N, d), their mask, and the conditioning
        (B, d). From the feature cache when the batch has no camera frames, else through the
        backbone; in training, instructions may be swapped for another phrasing (`_paraphrase`)."""
        if self._from_cache_rows(batch):
            return self._cnn_inputs(batch)[0] if self.model.separates_text else self._from_cache(batch)
        frames, state, text = self._inputs(batch, live=live)
        return self._from_frames(frames, state, self._paraphrase(text), batch)

    def _inputs_and_rephrase(self, batch: dict[str, Tensor]):
        """Training: `decoder_inputs`, and a function giving them for other instructions on the same
        frames (the contrast's wrong ones). The CNN family's words enter after its image tokens, so
        those are read (or encoded) and projected once for all instructions."""
        if self.model.separates_text:
            return self._cnn_inputs(batch)
        return self.decoder_inputs(batch), lambda text: self.decoder_inputs({**batch, TASK: text})

    def _from_cache_rows(self, batch: dict[str, Tensor]) -> bool:
        if self.cache is None or any(k in batch for k in self.config.cameras):
            return False
        if "index" not in batch:
            raise KeyError(
                "training from a feature cache needs the batch's dataset frame 'index' (LeRobot "
                "datasets provide it) or the camera frames themselves"
            )
        return True

    def _from_cache(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor, Tensor]:
        state, text = self._state_and_text(batch)
        parts = self.cache.lookup(
            batch["index"], self._paraphrase(text), self.config.observation_delta_indices
        )
        return self.model.from_backbone_parts(parts, state, self._audio(batch), batch)

    def _cnn_inputs(self, batch: dict[str, Tensor]):
        """The CNN family's head inputs from dataset windows (cached rows or frames), and the
        function that decodes the same projected image tokens with other instructions."""
        state, text = self._state_and_text(batch)
        cached = self._from_cache_rows(batch)
        if cached:
            views = self.cache.random_views(len(text)) if self.training else None
            feats = self.cache.window_features(batch["index"], self.config.observation_delta_indices, views)
        else:
            self.model._ensure_backbone()
            feats = self.model.backbone.window_features(self._inputs(batch, live=False)[0])
        img = self.model.window_tokens(feats)
        audio = self._audio(batch) if cached else self._live_audio(batch)

        def words(instructions: list[str]) -> tuple[Tensor, Tensor]:
            if cached:
                return self.model.instruction_states(*self.cache.text_states(instructions))
            return self.model._text_states(instructions)

        def with_words(instructions: list[str]) -> tuple[Tensor, Tensor, Tensor]:
            return self.model.with_words(img, *words(self._paraphrase(instructions)), state, audio, batch)

        return with_words(text), with_words

    def _from_frames(self, frames, state, text, batch) -> tuple[Tensor, Tensor, Tensor]:
        return self.model.from_frames(frames, state, text, self._live_audio(batch), batch)

    def _live_audio(self, batch: dict[str, Tensor]) -> Tensor | None:
        """`_audio` for frames that arrive with their sound: absent audio is an error where required."""
        audio = self._audio(batch)
        if self.config.use_audio and audio is None and "audio" in self.config.required_modalities:
            raise KeyError(
                f"observation is missing {OBS_AUDIO!r}, which this policy requires (required_modalities)"
            )
        return audio

    # ----------------------------------------------------------------- inputs
    def _is_live(self, batch: dict[str, Tensor]) -> bool:
        """Live observations carry one frame per camera (B, C, H, W); datasets carry windows."""
        cam = self.config.cameras[0]
        return cam in batch and batch[cam].ndim == 4

    def _inputs(self, batch: dict[str, Tensor], live: bool) -> tuple[Tensor, Tensor, list[str]]:
        cfg = self.config
        missing = [k for k in cfg.cameras if k not in batch]
        if missing:
            raise KeyError(f"observation is missing camera(s) {missing}; this policy expects {cfg.cameras}")
        state, text = self._state_and_text(batch)
        frames = [resize_frames(batch[k], cfg.image_size) for k in cfg.cameras]
        if live:
            frame = torch.stack(frames, dim=1)  # (B, V, C, H, W)
            newest = self._frames.newest()
            if newest is not None and newest.shape != frame.shape:  # another batch size or camera set
                self._frames.reset()
            self._frames.append(frame)
            frames = torch.stack(self._frames.picked(), dim=1)  # (B, T, V, C, H, W)
        else:
            frames = torch.stack([f if f.ndim == 5 else f[:, None] for f in frames], dim=2)
        return frames, state, text

    def _state_and_text(self, batch: dict[str, Tensor]) -> tuple[Tensor, list[str]]:
        cfg = self.config
        if OBS_STATE not in batch:
            raise KeyError(f"observation is missing {OBS_STATE!r} (expected {self.state_dim} values)")
        state = batch[OBS_STATE]
        if state.shape[-1] != self.state_dim:
            raise ValueError(
                f"{OBS_STATE!r} has width {state.shape[-1]}, expected {self.state_dim} "
                f"({cfg.control_mode} state layout)"
            )
        state = state[:, -1] if state.ndim == 3 else state
        text = batch.get(TASK)
        if text is None:
            raise KeyError(f"batch has no {TASK!r}: Neon needs one instruction string per sample")
        if isinstance(text, str):
            text = [text]
        if not isinstance(text, (list, tuple)) or not all(isinstance(t, str) for t in text):
            raise TypeError(
                f"batch[{TASK!r}] must be a string or a list of strings, got {type(text).__name__}"
            )
        if len(text) != state.shape[0]:
            raise ValueError(f"batch[{TASK!r}] has {len(text)} instructions for a batch of {state.shape[0]}")
        return state, list(text)

    def _audio(self, batch: dict[str, Tensor]) -> Tensor | None:
        """The 16 kHz mono window (B, samples) when the policy hears; absent audio is no error."""
        audio = batch.get(OBS_AUDIO) if self.config.use_audio else None
        if audio is None:
            return None
        if audio.ndim == 1:  # one unbatched window (LeRobot's batch step leaves unknown keys alone)
            return audio[None]
        return audio[:, -1] if audio.ndim == 3 else audio  # (B, T, samples) windows: the current one

    def _paraphrase(self, text: list[str]) -> list[str]:
        """Training only: swap instructions for other phrasings of the same meaning."""
        table, p = self.config.paraphrases, self.config.paraphrase_prob
        if not (self.training and table and p > 0):
            return text
        out = []
        for t in text:
            alts = table.get(t)
            if alts and torch.rand(()) < p:
                t = alts[int(torch.randint(len(alts), ()))]
            out.append(t)
        return out

    # ----------------------------------------------------------------- checkpoints
    def _save_pretrained(self, save_directory: Path, state_dict: dict[str, Tensor] | None = None) -> None:
        """Frozen pretrained backbone weights are referenced by id/revision in config.json, not saved."""
        state = self.state_dict() if state_dict is None else state_dict
        frozen = self._frozen_pretrained_prefixes()
        state = {k: v for k, v in state.items() if not k.startswith(frozen)}
        state = {k: v.contiguous() for k, v in state.items()}
        super()._save_pretrained(save_directory, state_dict=state)
        backbone = self.model._modules.get("backbone")
        processor = backbone.code_built_processor() if backbone is not None else None
        if processor is not None:
            processor.save_pretrained(str(Path(save_directory) / SAVED_PROCESSOR_DIR))

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *, config: NeonConfig | None = None, **kwargs):
        """As LeRobot's, and records the checkpoint folder so a saved tokenizer/processor is reused."""
        if config is None and Path(pretrained_name_or_path).is_dir():
            from lerobot.configs.policies import PreTrainedConfig

            config = PreTrainedConfig.from_pretrained(pretrained_name_or_path)
            config.pretrained_path = Path(pretrained_name_or_path)
        return super().from_pretrained(pretrained_name_or_path, config=config, **kwargs)

    @classmethod
    def _load_as_safetensor(cls, model: NeonPolicy, model_file: str, map_location: str, strict: bool):
        """Load the decoder weights; only a pretrained backbone may be absent from the file (it was
        rebuilt from its id), anything else missing or unexpected is an error."""
        from safetensors.torch import load_file

        state = load_file(model_file, device=resolve_safetensors_device(map_location))
        if state and not any(k.startswith("model.") for k in state):  # saved before NeonNetwork (0.2)
            state = {f"model.{k}": v for k, v in state.items()}
        missing, unexpected = model.load_state_dict(state, strict=False)
        frozen = model._frozen_pretrained_prefixes()
        missing = [k for k in missing if not k.startswith(frozen)]
        if missing or unexpected:
            raise RuntimeError(
                f"checkpoint {model_file} does not match the policy: missing {missing[:10]}, "
                f"unexpected {unexpected[:10]}"
            )
        return model

    def generate_model_card(self, dataset_repo_id, model_type, license, tags, cfg=None, dataset_meta=None):
        """The Hub README LeRobot writes on `--policy.push_to_hub=true`: Neon's own card."""
        from huggingface_hub import ModelCard, ModelCardData

        from .evaluation.model_card import card_markdown

        data = ModelCardData(
            license=license or "apache-2.0",
            library_name="lerobot",
            pipeline_tag="robotics",
            tags=sorted(set(tags or []) | {"robotics", "lerobot", "neon", "unitree-g1"}),
            model_name=model_type,
            datasets=dataset_repo_id,
        )
        train = {"dataset": {"repo_id": dataset_repo_id}}
        if cfg is not None:
            train.update(steps=cfg.steps, batch_size=cfg.batch_size)
        dataset = None
        if dataset_meta is not None:
            dataset = {
                "episodes": dataset_meta.total_episodes,
                "frames": dataset_meta.total_frames,
                "fps": dataset_meta.fps,
            }
        body = card_markdown(
            self.config,
            self.trainable_parameters(),
            sum(p.numel() for p in self.parameters()),
            train=train,
            dataset=dataset,
            repo_id=self.config.repo_id,
        )
        return ModelCard(f"---\n{data.to_yaml()}\n---\n\n{body}")

    def _frozen_pretrained_prefixes(self) -> tuple[str, ...]:
        """State-dict prefixes rebuilt from a public source at load time, so never saved."""
        return tuple(f"model.{p}" for p in self.model.frozen_pretrained_prefixes())

    def trainable_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters() if p.requires_grad)


def _open_cache(config: NeonConfig):
    """Open and check `config.feature_cache`; give the policy the cached cameras as inputs (a cached
    dataset has no videos, but the checkpoint must expect live frames from them)."""
    if not config.feature_cache:
        return None
    from lerobot.configs.types import FeatureType, PolicyFeature

    from .data.feature_cache import FeatureCache

    if (
        not (Path(config.feature_cache) / "cache.json").is_file()
        and config.camera_keys
        and all(k in config.input_features for k in config.camera_keys)
    ):
        return None  # a checkpoint trained from a cache, now used on live frames (eval, serving)
    if config.use_audio and family(config) == "qwen2_5_omni":
        raise ValueError(
            "feature_cache with use_audio=True on Qwen2.5-Omni: the cache holds the video + text tokens only, "
            "and Omni mixes audio into them; train live (no feature_cache) or with use_audio=False"
        )
    cache = FeatureCache(config.feature_cache)
    if not config.camera_keys:
        config.camera_keys = list(cache.identity["cameras"])
    cache.check(config)
    for cam, (h, w, c) in cache.camera_shapes.items():
        config.input_features.setdefault(cam, PolicyFeature(FeatureType.VISUAL, (c, h, w)))
    return cache


def _fit_drop_to_episodes(config: NeonConfig, dataset_meta) -> None:
    """lerobot-train's sampler skips every episode no longer than `drop_n_last_frames` and fails on
    a dataset with none left; keep at least each episode's first frame instead (a warning says so)."""
    episodes = getattr(dataset_meta, "episodes", None)
    if not config.drop_n_last_frames or episodes is None:
        return
    lengths = [
        b - a for a, b in zip(episodes["dataset_from_index"], episodes["dataset_to_index"], strict=True)
    ]
    shortest = min(lengths, default=config.drop_n_last_frames + 1)
    if shortest <= config.drop_n_last_frames:
        logging.getLogger(__name__).warning(
            "drop_n_last_frames=%d would leave no frame of the %d-frame episodes; using %d",
            config.drop_n_last_frames,
            shortest,
            shortest - 1,
        )
        config.drop_n_last_frames = shortest - 1


def _check_action_names(config: NeonConfig, dataset_meta) -> None:
    """Names over indices: a dataset whose action names differ from the control mode is refused."""
    names = (dataset_meta.features.get(ACTION) or {}).get("names")
    if isinstance(names, dict):  # some datasets store {"motors": [...]}
        names = next(iter(names.values()), None)
    if names and list(names) != list(config.action_names):
        raise ValueError(
            f"dataset action names {list(names)} do not match control_mode={config.control_mode!r}, "
            f"which expects {list(config.action_names)}"
        )
