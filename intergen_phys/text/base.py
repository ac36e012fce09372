"""The text-encoder interface: ``encode(list[str]) -> (N, D)`` float32 embeddings."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import torch

from intergen_phys.errors import IntergenPhysError


class TextError(IntergenPhysError):
    """A prompt is empty, not a string, or a text encoder cannot be built."""


#: The longest prompt accepted (characters). The encoders read 77 CLIP tokens or 256 word pieces,
#: roughly 300 to 1,000 characters of English: text beyond that would be cut silently.
MAX_PROMPT_CHARS = 1000


def check_prompts(texts: Sequence[str], source: str | None = None) -> list[str]:
    """Validate prompts: a non-empty list of strings, none empty after stripping whitespace, none
    longer than :data:`MAX_PROMPT_CHARS`."""
    if isinstance(texts, str):
        raise TextError("expected a list of prompts, got a single string", source)
    texts = list(texts)
    if not texts:
        raise TextError("no prompts given", source)
    for i, text in enumerate(texts):
        if not isinstance(text, str):
            raise TextError(f"prompt {i} is {type(text).__name__}, not a string", source)
        if not text.strip():
            raise TextError(f"prompt {i} is empty", source)
        if len(text) > MAX_PROMPT_CHARS:
            raise TextError(f"prompt {i} ({text[:40]!r}...) has {len(text)} characters; at most "
                            f"{MAX_PROMPT_CHARS} are accepted (the text encoders read only the first ~256 word "
                            "pieces)", source)
    return texts


class TextEncoder(ABC):
    """Maps prompts to conditioning vectors for the denoiser.

    ``name`` identifies the encoder in checkpoints (a model trained with one encoder must
    be sampled with the same one); ``dim`` is the embedding width the denoiser's
    ``text_dim`` must equal.
    """

    name: str
    dim: int

    def encode(self, texts: Sequence[str]) -> torch.Tensor:
        """``(N, dim)`` float32 embeddings of ``texts`` (validated: non-empty strings)."""
        return self._encode(check_prompts(texts))

    @abstractmethod
    def _encode(self, texts: list[str]) -> torch.Tensor: ...
