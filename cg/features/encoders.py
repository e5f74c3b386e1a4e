"""Loading an open_clip model (hub tag, local state-dict file, or random init) and encoding with it."""
from __future__ import annotations

import hashlib
import logging
import socket
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import open_clip
import torch
import torch.nn.functional as F
from tqdm import tqdm
from huggingface_hub import constants as hub_constants

from cg.data.errors import DataError
from cg.data.safe_pickle import load_tensors
from cg.features.cache import FeatureCache
from cg.features.errors import FeatureError
from cg.features.store import store_stem

log = logging.getLogger(__name__)

PRECISIONS = ("auto", "fp32", "fp16", "bf16")
AUTOCAST_DTYPES = {"fp16": torch.float16, "bf16": torch.bfloat16}
NAME_OVERRIDES = {"childs_room": "child's room"}  # names whose plain underscore-to-space form reads wrong
HUB_HOST = "huggingface.co"  # where open_clip's tags download their weights from
SCHEMAS = ("hf-hub:", "local-dir:")  # open_clip model names that are not in its built-in list
_HUB_HINT = ("a tag needs the hub (open_clip downloads its weights from Hugging Face); without network "
             "pass arch.weights=/path/to/file (an open_clip state dict) instead")


@dataclass(frozen=True)
class EncoderSpec:
    """Which model to load and how to run it.

    ``weights`` (a local open_clip state dict) wins over ``pretrained`` (a hub tag); neither means a
    random init seeded by ``seed``. ``image_size`` overrides the model's input resolution (tests and
    demos: pretrained weights expect their own). ``device``: auto/cpu/cuda[:N]; ``precision``: auto
    (fp16 on GPU, fp32 on CPU), fp32, fp16 or bf16 (autocast).
    """

    model: str
    pretrained: str | None = None
    weights: str | None = None
    image_size: int | None = None
    seed: int = 0
    device: str = "auto"
    precision: str = "auto"


@dataclass
class ClipEncoder:
    """A loaded model in eval mode with its image preprocessing, tokenizer and provenance."""

    model: torch.nn.Module
    preprocess: Callable[[Any], torch.Tensor]
    tokenizer: Callable[[list[str]], torch.Tensor]
    device: torch.device
    precision: str
    weights_id: str
    quick_gelu: bool
    spec: EncoderSpec

    @property
    def key(self) -> str:
        """Filesystem-safe id of all that changes the features: model, weights, size, precision, activation."""
        gelu = "__quickgelu" if self.quick_gelu else ""
        return f"{store_stem(self.spec.model, self.weights_id, self.spec.image_size)}__{self.precision}{gelu}"

    def meta(self) -> dict[str, Any]:
        """Provenance recorded in the store."""
        spec = self.spec
        return {"model": spec.model, "pretrained": None if spec.weights else spec.pretrained, "weights": spec.weights,
                "weights_id": self.weights_id, "image_size": spec.image_size, "precision": self.precision,
                "quick_gelu": self.quick_gelu, "random_init": self.weights_id.startswith("random-init"),
                "open_clip": open_clip.__version__}

    def encode_images(self, batch: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) preprocessed images -> (B, d) float32 unit rows on the CPU."""
        with torch.inference_mode(), self._autocast():
            features = self.model.encode_image(batch.to(self.device))
        return F.normalize(features.float(), dim=-1).cpu()

    def encode_texts(self, names: list[str], templates: list[str], batch_size: int,
                     cache: FeatureCache | None = None) -> torch.Tensor:
        """(N, d) float32 unit rows: per name, the mean of its unit prompt embeddings, renormalised.

        With ``cache``, a prompt already encoded by this encoder is read from it, and new ones are added
        batch by batch (an interrupted run keeps what it encoded)."""
        prompts = [template.format(render_name(name)) for name in names for template in templates]
        keys = [prompt_key(prompt) for prompt in prompts]
        found = {key: cache.get(key) for key in set(keys)} if cache is not None else {}
        pending = sorted({p for p, k in zip(prompts, keys) if found.get(k) is None})
        with tqdm(total=len(pending), unit="prompt", desc="text", disable=None if pending else True) as bar:
            for start in range(0, len(pending), batch_size):
                batch = pending[start:start + batch_size]
                tokens = self.tokenizer(batch).to(self.device)
                with torch.inference_mode(), self._autocast():
                    rows = F.normalize(self.model.encode_text(tokens).float(), dim=-1).cpu()
                encoded = {prompt_key(prompt): row for prompt, row in zip(batch, rows)}
                found.update(encoded)
                if cache is not None:
                    cache.add(encoded)
                bar.update(len(batch))
        per_prompt = torch.stack([found[key] for key in keys]).view(len(names), len(templates), -1)
        return F.normalize(per_prompt.mean(dim=1), dim=-1)

    def _autocast(self) -> AbstractContextManager:
        dtype = AUTOCAST_DTYPES.get(self.precision)
        return torch.autocast(self.device.type, dtype=dtype) if dtype else nullcontext()


def prompt_key(prompt: str) -> str:
    """A prompt's key in the feature cache, apart from image content hashes."""
    return hashlib.sha256(b"prompt\0" + prompt.encode()).hexdigest()


def render_name(name: str) -> str:
    """How a CLIPGraphs name reads in a prompt: 'childs_room' -> "child's room", 'alarm_clock' -> 'alarm clock'."""
    return NAME_OVERRIDES.get(name, name.replace("_", " "))


def load_encoder(spec: EncoderSpec) -> ClipEncoder:
    """Build the model of ``spec``; any failure raises one FeatureError saying what to do."""
    device = _device(spec.device)
    precision = _precision(spec.precision, device)
    pretrained = None if spec.weights else spec.pretrained
    if spec.weights and spec.pretrained:
        log.info("arch.weights=%s is used instead of arch.pretrained=%s", spec.weights, spec.pretrained)
    _check_names(spec.model, pretrained)
    # A weights file stands in for the tag's weights, so it takes the tag's activation too.
    gelu = quick_gelu(spec.model, spec.pretrained)
    model, preprocess = _create(spec.model, pretrained, spec.image_size, spec.seed, gelu)
    if spec.weights:
        load_weights_file(model, Path(spec.weights))
    elif not pretrained:
        log.warning("%s has no pretrained tag and no weights file: random init (seed %d), features are noise",
                    spec.model, spec.seed)
    model.to(device).eval()
    tokenizer = open_clip.get_tokenizer(spec.model)
    return ClipEncoder(model, preprocess, tokenizer, device, precision, weights_id(spec), gelu, spec)


def weights_id(spec: EncoderSpec) -> str:
    """'sha256-<16 hex>' of the weights file, else the pretrained tag, else 'random-init-seed<seed>'."""
    if spec.weights:
        path = Path(spec.weights)
        if not path.is_file():
            raise FeatureError(f"arch.weights={path}: no such file")
        return f"sha256-{_file_sha256(path)[:16]}"
    return spec.pretrained or f"random-init-seed{spec.seed}"


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError as err:
        raise FeatureError(f"extract.device={name!r}: expected auto, cpu or cuda[:N] ({err})") from err
    if device.type == "cuda" and not torch.cuda.is_available():
        raise FeatureError(f"extract.device={name!r}: no CUDA device here; use extract.device=auto or cpu")
    return device


def _precision(name: str, device: torch.device) -> str:
    if name not in PRECISIONS:
        raise FeatureError(f"extract.precision={name!r}: expected one of {PRECISIONS}")
    if name == "auto":
        return "fp16" if device.type == "cuda" else "fp32"
    if name == "fp16" and device.type != "cuda":
        raise FeatureError("extract.precision=fp16 needs a CUDA device; use fp32 or bf16 on the CPU")
    return name


def _check_names(model: str, pretrained: str | None) -> None:
    """Refuse unknown models and tags before open_clip tries (and retries) the network for them."""
    if not model.startswith(SCHEMAS) and model not in open_clip.list_models():
        raise FeatureError(f"arch.model={model!r} is not an open_clip model (see open_clip.list_models())")
    if pretrained and not model.startswith(SCHEMAS) and not open_clip.get_pretrained_cfg(model, pretrained):
        tags = open_clip.list_pretrained_tags_by_model(model)
        raise FeatureError(f"arch.pretrained={pretrained!r} is not an open_clip tag for {model} (valid: {tags}); "
                           f"{_HUB_HINT}")


def quick_gelu(model: str, tag: str | None) -> bool:
    """Whether ``tag``'s weights need QuickGELU, which open_clip does not switch on by itself (RN50/openai)."""
    if not tag or model.startswith(SCHEMAS):
        return False
    return bool(open_clip.get_pretrained_cfg(model, tag).get("quick_gelu"))


def _create(model: str, pretrained: str | None, image_size: int | None, seed: int,
            gelu: bool) -> tuple[torch.nn.Module, Any]:
    # A private RNG keeps a random init reproducible without reseeding the caller's generator.
    with torch.random.fork_rng(devices=[]), _cache_only_when_offline(pretrained) as offline:
        torch.manual_seed(seed)
        try:
            built, _, preprocess = open_clip.create_model_and_transforms(
                model, pretrained=pretrained, force_image_size=image_size, force_quick_gelu=gelu)
        except (RuntimeError, OSError, ValueError) as err:
            if offline:
                raise FeatureError(f"arch.pretrained={pretrained!r} for {model}: the weights are not in the local "
                                   f"cache and the model hub ({HUB_HOST}) cannot be reached; {_HUB_HINT}") from None
            if pretrained:
                raise FeatureError(f"arch.pretrained={pretrained!r} for {model}: could not load ({err}); "
                                   f"{_HUB_HINT}") from err
            raise FeatureError(f"arch.model={model!r}: open_clip could not build it ({err})") from err
    return built, preprocess


@contextmanager
def _cache_only_when_offline(pretrained: str | None) -> Iterator[bool]:
    """Yields whether the hub is out of reach; then weights come from the local cache only, at once
    (open_clip would otherwise retry the download for over a minute)."""
    if not pretrained or _reachable(HUB_HOST):
        yield False
        return
    before, quiet = hub_constants.HF_HUB_OFFLINE, logging.getLogger("open_clip")
    level = quiet.level
    hub_constants.HF_HUB_OFFLINE = True  # read by huggingface_hub at every call, not only at import
    quiet.setLevel(logging.CRITICAL)  # its "failed to download" log would repeat the one error we raise
    try:
        yield True
    finally:
        hub_constants.HF_HUB_OFFLINE = before
        quiet.setLevel(level)


def _reachable(host: str, timeout: float = 3.0) -> bool:
    try:
        socket.create_connection((host, 443), timeout=timeout).close()
    except OSError:
        return False
    return True


def load_weights_file(model: torch.nn.Module, path: Path) -> None:
    """Load a state dict saved with torch.save into ``model``, refusing anything but tensors (no code runs)."""
    if not path.is_file():
        raise FeatureError(f"arch.weights={path}: no such file")
    try:
        state = load_tensors(path)
    except DataError as err:
        raise FeatureError(f"arch.weights={err}") from None
    if isinstance(state, dict) and isinstance(state.get("state_dict"), dict):
        state = state["state_dict"]  # open_clip training checkpoints wrap the weights
    if not isinstance(state, dict) or not all(isinstance(key, str) for key in state):
        raise FeatureError(f"arch.weights={path}: holds a {type(state).__name__}, expected a state dict (str keys)")
    state = {key.removeprefix("module."): value for key, value in state.items()}
    try:
        result = model.load_state_dict(state, strict=False)
    except RuntimeError as err:
        raise FeatureError(f"arch.weights={path}: tensor shapes do not fit the model ({err})") from err
    if result.missing_keys or result.unexpected_keys:
        raise FeatureError(f"arch.weights={path}: does not fit the model: {len(result.missing_keys)} missing keys "
                           f"{result.missing_keys[:3]}, {len(result.unexpected_keys)} unexpected "
                           f"{result.unexpected_keys[:3]}")


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()
