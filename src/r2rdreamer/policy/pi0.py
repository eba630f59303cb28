"""lerobot's pi0 on our datasets: its config from a dataset's features, and its processors with a
tokenizer from a local folder.

pi0 reads, per frame: every ``observation.images.*`` camera (resized with padding to 224x224 and
scaled to [-1, 1] inside the policy), ``observation.state`` (zero-padded to ``max_state_dim``),
the frame's ``task`` string (the episode's instruction; newline-terminated and tokenised by
PaliGemma's tokenizer into ``tokenizer_max_length`` tokens), and a chunk of ``chunk_size`` future
actions (zero-padded to ``max_action_dim``, ``action_is_pad`` past the episode's end). All of it
comes from the LeRobot dataset as written by ``augment``; nothing is converted on disk.

lerobot's pi0 processor fetches the tokenizer from the Hub by name
(``google/paligemma-3b-pt-224``); ``tokenizer`` names a local copy instead, for machines without
a network, and is what the saved processor then records.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator
from typing import Any

from r2rdreamer.core.errors import InputError
from r2rdreamer.core.mapping import typed_settings

HUB_TOKENIZER = "google/paligemma-3b-pt-224"
PI0_SETTINGS: dict[str, Any] = dict(paligemma_variant="gemma_2b", action_expert_variant="gemma_300m",
                                    chunk_size=50, n_action_steps=50)


def pi0_config(inputs, outputs, device: str, overrides: dict[str, Any] | None = None):
    """lerobot's ``PI0Config`` for these features (bfloat16 on CUDA, float32 on the CPU)."""
    from lerobot.policies.pi0.configuration_pi0 import PI0Config

    settings = {**PI0_SETTINGS, "dtype": "bfloat16" if device == "cuda" else "float32", **typed_settings(PI0Config, overrides or {}, "overrides")}
    try:
        return PI0Config(input_features=inputs, output_features=outputs, device=device, **settings)
    except (TypeError, ValueError) as err:
        raise InputError(f"bad pi0 setting: {err}", "overrides") from None


@contextlib.contextmanager
def tokenizer_from(path: str | None) -> Iterator[None]:
    """Within this block lerobot's pi0 processors load their tokenizer from ``path``."""
    from lerobot.policies.pi0 import processor_pi0

    if path is None:
        yield
        return
    original = processor_pi0.TokenizerProcessorStep

    def step(**kwargs):
        return original(**{**kwargs, "tokenizer_name": str(path)})

    processor_pi0.TokenizerProcessorStep = functools.wraps(original)(step)
    try:
        yield
    finally:
        processor_pi0.TokenizerProcessorStep = original


def pi0_processors(cfg, stats: dict, tokenizer: str | None):
    """lerobot's pi0 pre/post-processors, normalised with ``stats``, tokenising with ``tokenizer``."""
    from lerobot.policies.pi0.processor_pi0 import make_pi0_pre_post_processors

    try:
        with tokenizer_from(tokenizer):
            return make_pi0_pre_post_processors(cfg, dataset_stats=stats)
    except OSError as err:
        where = tokenizer or HUB_TOKENIZER
        raise InputError(f"cannot load pi0's tokenizer {where!r} ({str(err).splitlines()[0]}); give a local copy "
                         "of PaliGemma's tokenizer", "tokenizer") from None
