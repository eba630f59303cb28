"""A pi0 of lerobot's own classes at a size a CPU test can train: lerobot's PaliGemma-with-expert
model is built from the ``gemma_2b`` / ``gemma_300m`` variants with a 257k vocabulary and a
400M-parameter SigLIP; here the same classes get a 64-wide, one-layer Gemma, a one-layer SigLIP
and a vocabulary of ``VOCAB``, with a word-level tokenizer written to a folder (PaliGemma's is a
download)."""

from __future__ import annotations

import re
from pathlib import Path

VOCAB = 512


def shrink_pi0(monkeypatch) -> None:
    from lerobot.policies.pi0 import modeling_pi0 as m

    # 8 heads: lerobot reshapes the joint attention to 8 heads
    tiny = m.GemmaConfig(width=64, depth=1, mlp_dim=128, num_heads=8, num_kv_heads=1, head_dim=8)
    vlm_cls, expert_cls = m.PaliGemmaForConditionalGenerationWithPiGemma, m.PiGemmaForCausalLM

    def vlm(config):
        v = config.vision_config
        v.hidden_size, v.intermediate_size, v.num_hidden_layers, v.num_attention_heads = 32, 64, 1, 2
        v.patch_size, v.projection_dim = 32, tiny.width
        config.text_config.vocab_size = config._vocab_size = VOCAB
        return vlm_cls(config=config)

    def expert(config):
        config.vocab_size = VOCAB
        return expert_cls(config=config)

    monkeypatch.setattr(m, "get_gemma_config", lambda variant: tiny)
    monkeypatch.setattr(m, "PaliGemmaForConditionalGenerationWithPiGemma", vlm)
    monkeypatch.setattr(m, "PiGemmaForCausalLM", expert)


def word_tokenizer(texts: list[str], folder: Path) -> Path:
    """A word-level fast tokenizer over ``texts`` saved to ``folder`` (loads with AutoTokenizer)."""
    from tokenizers import Tokenizer, models, pre_tokenizers
    from transformers import PreTrainedTokenizerFast

    words = sorted({w for t in texts for w in re.findall(r"\w+|[^\w\s]+", t)})
    vocab = {w: i for i, w in enumerate(["<pad>", "<unk>", "<bos>", "<eos>", *words])}
    assert len(vocab) <= VOCAB
    tok = Tokenizer(models.WordLevel(vocab, unk_token="<unk>"))
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    fast = PreTrainedTokenizerFast(tokenizer_object=tok, pad_token="<pad>", unk_token="<unk>", bos_token="<bos>",
                                   eos_token="<eos>")
    fast.save_pretrained(folder)
    return folder
