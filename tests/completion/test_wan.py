"""The learned completion model's parts on the tiny preset (random weights, CPU, seconds):
latent-resolution masks, codecs, the zero-initialised control branch, the loss."""

import pytest
import torch

from r2rdreamer.completion.wan.latents import PixelCodec, WanVAECodec, latent_mask
from r2rdreamer.completion.wan.loss import loss_weights, noised, weighted_flow_matching
from r2rdreamer.completion.wan.model import (PRESETS, ControlledWan, HashedPrompt, build_transformer,
                                             expand_patch_embedding)


def test_latent_mask_takes_frame_zero_alone_then_temporal_groups_and_pools_space():
    holes = torch.zeros(1, 9, 4, 4)
    holes[0, 0, :2, :2] = 1  # frame 0: the whole top-left 2x2 block
    holes[0, 1:5, 0, 0] = 1  # frames 1-4: one pixel of the top-left block in each
    holes[0, 8] = 1  # frame 8 (group 2 = frames 5..8): a whole frame
    q = latent_mask(holes, temporal=4, spatial=2)
    assert q.shape == (1, 1, 3, 2, 2)
    torch.testing.assert_close(q[0, 0, 0], torch.tensor([[1.0, 0.0], [0.0, 0.0]]))
    torch.testing.assert_close(q[0, 0, 1], torch.tensor([[0.25, 0.0], [0.0, 0.0]]))
    torch.testing.assert_close(q[0, 0, 2], torch.full((2, 2), 0.25))
    with pytest.raises(ValueError, match="1 \\+ 4 k frames"):
        latent_mask(torch.zeros(1, 8, 4, 4), 4, 2)


def test_pixel_codec_is_exact_and_wan_vae_codec_has_wans_shapes():
    video = torch.rand(2, 3, 5, 16, 24) * 2 - 1
    codec = PixelCodec(4)
    z = codec.encode(video)
    assert z.shape == (2, 48, 5, 4, 6)
    torch.testing.assert_close(codec.decode(z), video)
    from diffusers import AutoencoderKLWan

    torch.manual_seed(0)
    vae = WanVAECodec(AutoencoderKLWan(**PRESETS["tiny"].vae).eval())
    with torch.no_grad():
        z = vae.encode(torch.rand(1, 3, 9, 32, 32) * 2 - 1)
        assert z.shape == (1, 16, 3, 4, 4)  # 1 + 8 / 4 latent frames, 32 / 8 pixels
        assert vae.decode(z).shape == (1, 3, 9, 32, 32)


def _tiny_inputs(seed=0, channels=16):
    g = torch.Generator().manual_seed(seed)
    shape = (2, channels, 3, 4, 4)
    return (torch.randn(shape, generator=g), torch.randn(shape, generator=g), torch.rand(2, 1, 3, 4, 4, generator=g),
            torch.rand(2, generator=g), torch.randn(2, 6, 32, generator=g))


def test_expanding_a_pretrained_patch_embedding_keeps_its_output():
    from diffusers import WanTransformer3DModel

    torch.manual_seed(0)
    cfg = dict(PRESETS["tiny"].transformer, in_channels=16, out_channels=16)
    base = WanTransformer3DModel(**cfg).eval()
    x, control, q, tau, text = _tiny_inputs()
    timestep = (1 - tau) * 1000
    with torch.no_grad():
        before = base(x, timestep=timestep, encoder_hidden_states=text, return_dict=False)[0]
        model = ControlledWan(expand_patch_embedding(base, 33), 16, mask_channel=True).eval()
        after = -model.velocity(x, control, q, tau, text)  # Wan's own sign
    torch.testing.assert_close(after, before, rtol=0, atol=1e-6)
    assert model.transformer.config.in_channels == 33
    with pytest.raises(ValueError, match="control branch needs 33"):
        ControlledWan(WanTransformer3DModel(**cfg), 16)


def test_forward_and_backward_reach_the_control_branch():
    torch.manual_seed(0)
    model = ControlledWan(build_transformer(PRESETS["tiny"], 16), 16)
    prompt = HashedPrompt(32, tokens=6)
    x1, control, q, tau, _ = _tiny_inputs(1)
    x0, x_tau = noised(x1, tau, torch.Generator().manual_seed(2))
    reference = x1[:, :, :1]
    v = model.velocity(x_tau, control, q, tau, prompt(["put the onion in the pot", "hang the cup"]), reference)
    assert v.shape == x1.shape
    valid = torch.ones(2, 1, 3, 1, 1)
    valid[:, :, 0] = 0  # the reference frame is given
    loss = weighted_flow_matching(v, x0, x1, q, lam=2.0, valid=valid)
    loss.backward()
    grad = model.transformer.patch_embedding.weight.grad
    assert torch.isfinite(loss) and grad[:, 16:32].abs().sum() > 0 and grad[:, 32].abs().sum() > 0
    assert prompt.embed.weight.grad is not None


def test_loss_weighting_matches_a_hand_computed_case():
    torch.testing.assert_close(loss_weights(torch.tensor([0.0, 0.5, 1.0]), 3.0), torch.tensor([4.0, 2.5, 1.0]))
    x0 = torch.zeros(1, 1, 1, 1, 2)
    x1 = torch.ones(1, 1, 1, 1, 2)  # target velocity 1 everywhere
    v = torch.tensor([[[[[3.0, 0.0]]]]])  # residuals 2 and -1
    q = torch.tensor([[[[[0.0, 1.0]]]]])  # the first cell is given (weight 1 + 2), the second a hole
    # ((3 * 2)^2 + (1 * -1)^2) / 2
    torch.testing.assert_close(weighted_flow_matching(v, x0, x1, q, lam=2.0), torch.tensor(18.5))
    torch.testing.assert_close(weighted_flow_matching(v, x0, x1, q, lam=0.0), torch.tensor(2.5))


def _small_checkpoint(tmp_path, trained_size=None, name="ckpt"):
    from r2rdreamer.completion.wan.checkpoint import build, save

    cm = build("small-cpu", overrides={"num_layers": 1, "num_attention_heads": 2, "attention_head_dim": 16,
                                       "ffn_dim": 32})
    cm.trained_size = trained_size
    save(cm, tmp_path / name)
    return tmp_path / name


def test_chunks_overlap_by_one_frame_and_later_chunks_start_from_the_last_generated_frame(tmp_path, monkeypatch):
    import numpy as np

    from r2rdreamer.completion.wan.checkpoint import load
    from r2rdreamer.completion.wan.sample import ChunkedSampler, SamplerConfig

    cm = load(_small_checkpoint(tmp_path))
    sampler = ChunkedSampler(cm.model, cm.codec, cm.prompt(["stack"]), chunk=5, config=SamplerConfig(steps=1))
    calls = []
    real = sampler.generate_chunk

    def spy(control, holes, reference, index):
        out = real(control, holes, reference, index)
        calls.append((control.shape, None if reference is None else reference.copy(), out.copy()))
        return out

    monkeypatch.setattr(sampler, "generate_chunk", spy)
    rng = np.random.default_rng(0)
    control = rng.integers(0, 255, (11, 20, 28, 3), dtype=np.uint8)  # 20x28: padded to the 8-px grid, cropped
    holes = rng.random((11, 20, 28)) < 0.3
    frames = list(sampler(zip(control, holes)))
    assert len(frames) == 11 and frames[0].shape == (20, 28, 3)
    assert [c[0][0] for c in calls] == [5, 5, 3]  # frames 0-4, 4-8, 8-10
    assert calls[0][1] is None
    # a later chunk's reference is the previous chunk's last frame as yielded (colour-matched), once
    np.testing.assert_array_equal(calls[1][1], frames[4])
    np.testing.assert_array_equal(calls[2][1], frames[8])


def test_composition_keeps_every_control_pixel_beyond_the_feather_exactly():
    import numpy as np
    from scipy.ndimage import distance_transform_edt

    from r2rdreamer.completion.base import compose

    rng = np.random.default_rng(1)
    control = rng.integers(0, 255, (40, 50, 3), dtype=np.uint8)
    generated = rng.integers(0, 255, (40, 50, 3), dtype=np.uint8)
    unknown = np.zeros((40, 50), bool)
    unknown[10:20, 15:30] = True
    np.testing.assert_array_equal(compose(control, unknown, generated, 0)[~unknown], control[~unknown])
    out = compose(control, unknown, generated, 2)
    far = distance_transform_edt(~unknown) > 3  # beyond the 2-px blend
    np.testing.assert_array_equal(out[far], control[far])
    np.testing.assert_array_equal(out[unknown], generated[unknown])


def test_a_checkpoint_loads_back_identically_and_a_bad_folder_is_refused(tmp_path):
    from r2rdreamer.completion.wan.checkpoint import check, load
    from r2rdreamer.core.errors import InputError

    path = _small_checkpoint(tmp_path)
    a, b = load(path), load(path)
    for (name, x), (_, y) in zip(a.modules().state_dict().items(), b.modules().state_dict().items()):
        torch.testing.assert_close(x, y, rtol=0, atol=0, msg=name)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="not a completion checkpoint"):
        load(tmp_path / "empty")
    assert a.trained_size is None  # saved before any training: no size recorded
    meta = path / "checkpoint.json"
    meta.write_text(meta.read_text().replace('"trained_size": null', '"trained_size": [64, 0]'))
    for refuse in (check, load):  # augment's check refuses it before anything is written
        with pytest.raises(InputError, match="trained_size must be") as err:
            refuse(path)
        assert str(meta) in str(err.value)


def test_data_prediction_turns_the_clean_estimate_into_the_velocity():
    torch.manual_seed(0)
    model = ControlledWan(build_transformer(PRESETS["tiny"], 16), 16, prediction="data")
    x, control, q, tau, text = _tiny_inputs(3)
    with torch.no_grad():
        sigma_t = (1 - tau) * 1000
        x_hat = model.transformer(torch.cat([x, control, q], 1), timestep=sigma_t[:, None].expand(2, 12),
                                  encoder_hidden_states=text, return_dict=False)[0]
        v = model.velocity(x, control, q, tau, text)
    torch.testing.assert_close(v, (x_hat - x) / (1 - tau).view(-1, 1, 1, 1, 1), rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="prediction must be"):
        ControlledWan(build_transformer(PRESETS["tiny"], 16), 16, prediction="noise")


def test_the_fused_background_becomes_control_pixels_and_the_model_sees_only_the_rest(tmp_path, monkeypatch):
    import numpy as np

    from r2rdreamer.completion.base import CompletionContext
    from r2rdreamer.completion.wan.backend import WanCompletion
    from r2rdreamer.completion.wan.sample import ChunkedSampler, SamplerConfig
    from r2rdreamer.projection.render import ENVIRONMENT, ControlFrame

    h, w = 16, 16
    holes = np.zeros((h, w), bool)
    holes[4:12, 4:12] = True
    label = np.full((h, w), ENVIRONMENT, np.int16)
    label[8:12, 4:12] = 1  # the lower half of the hole is on object 1: the background cannot fill it
    rgb = np.where(holes[..., None], 0, np.full((h, w, 3), 90)).astype(np.uint8)
    frames = [ControlFrame(rgb=rgb, unmasked=rgb, holes=holes, depth=np.ones((h, w), np.float32), label=label)] * 5
    background = np.full((h, w, 3), 200, np.uint8)
    known = np.ones((h, w), bool)
    seen = []
    real = ChunkedSampler.__call__

    def spy(self, pairs):
        pairs = list(pairs)
        seen.extend(q.copy() for _, q in pairs)
        return real(self, iter(pairs))

    monkeypatch.setattr(ChunkedSampler, "__call__", spy)
    wan = WanCompletion(_small_checkpoint(tmp_path), SamplerConfig(steps=1), chunk=5, feather=0)
    out = list(wan.complete(iter(frames), CompletionContext(background=background, background_known=known)))
    expected = holes & (label == 1)
    assert all((q == expected).all() for q in seen)  # the model is asked for the object part only
    assert all((f[4:8, 4:12] == 200).all() and (f[~holes] == 90).all() for f in out)
    seen.clear()
    off = WanCompletion(_small_checkpoint(tmp_path), SamplerConfig(steps=1), chunk=5, feather=0, background=False)
    list(off.complete(iter(frames), CompletionContext(background=background, background_known=known)))
    assert all((q == holes).all() for q in seen)


def test_the_diffusers_scheduler_reproduces_the_hand_written_euler_sampler(tmp_path, monkeypatch):
    """``generate_chunk`` on diffusers' FlowMatchEulerDiscreteScheduler gives what the previous
    sampler gave: Euler in tau from noise to data on ``linspace(1, 0, steps + 1)`` sigmas with
    Wan's shift (same grid, same steps; the latents agree to float32 rounding, the frames to
    one 8-bit level)."""
    import numpy as np
    import torch

    from r2rdreamer.completion.wan.checkpoint import load
    from r2rdreamer.completion.wan.sample import ChunkedSampler, SamplerConfig, make_scheduler

    for steps, shift in ((4, 1.0), (6, 3.0)):
        sigma = np.linspace(1.0, 0.0, steps + 1)
        expected = shift * sigma / (1 + (shift - 1) * sigma)
        np.testing.assert_allclose(make_scheduler(steps, shift).sigmas.numpy(), expected, atol=1e-6)

    cm = load(_small_checkpoint(tmp_path))
    config = SamplerConfig(steps=4, shift=3.0, color_match=False, seed=5)
    sampler = ChunkedSampler(cm.model, cm.codec, cm.prompt(["stack"]), chunk=5, config=config)
    rng = np.random.default_rng(1)
    control = rng.integers(0, 255, (5, 16, 16, 3), dtype=np.uint8)
    holes = rng.random((5, 16, 16)) < 0.4
    latents = []
    decode = cm.codec.decode

    def keep(x):
        latents.append(x.clone())
        return decode(x)

    monkeypatch.setattr(cm.codec, "decode", keep)
    ours = sampler.generate_chunk(control, holes, None, 0)

    def hand_written():  # the sampler before it used diffusers' scheduler
        from r2rdreamer.completion.wan.latents import latent_mask, video_tensor

        c, q = sampler._pad(control, holes)
        c_lat = cm.codec.encode(video_tensor(c))
        q_lat = latent_mask(torch.from_numpy(q)[None], cm.codec.temporal, cm.codec.spatial)
        g = torch.Generator().manual_seed(int(np.random.SeedSequence([5, 0]).generate_state(1)[0]))
        x = torch.randn(c_lat.shape, generator=g).to(c_lat)
        s = torch.linspace(1.0, 0.0, 5, dtype=torch.float64)
        taus = (1.0 - 3.0 * s / (1.0 + 2.0 * s)).float()
        for k in range(4):
            x = x + (taus[k + 1] - taus[k]) * cm.model.velocity(x, c_lat, q_lat, taus[k].expand(1),
                                                                 cm.prompt(["stack"]), None)
        return x

    with torch.no_grad():
        reference = hand_written()
    torch.testing.assert_close(latents[0], reference, atol=1e-5, rtol=1e-5)
    with torch.no_grad():
        ref_frames = ((decode(reference)[0].permute(1, 2, 3, 0).clamp(-1, 1) + 1) * 127.5).round().to(torch.uint8)
    assert np.abs(ours.astype(int) - ref_frames.numpy()[:5, :16, :16].astype(int)).max() <= 1


def test_a_model_frame_averages_known_colours_and_marks_any_covered_hole():
    import numpy as np

    from r2rdreamer.completion.wan.backend import model_frame

    rgb = np.zeros((4, 8, 3), np.uint8)
    rgb[:, :4] = 40
    rgb[:, 4:] = 200
    holes = np.zeros((4, 8), bool)
    holes[0, 7] = True  # one hole pixel in the top-right 2x2 block
    rgb[holes] = 0
    small, small_holes = model_frame(rgb, holes, (4, 2))
    assert small.shape == (2, 4, 3) and small_holes.shape == (2, 4)
    assert small_holes.tolist() == [[False, False, False, True], [False, False, False, False]]
    assert (small[~small_holes][:, 0] == [40, 40, 200, 40, 40, 200, 200]).all()  # no hole black mixed in
    assert (small[small_holes] == 0).all()
    same = model_frame(rgb, holes, (8, 4))
    assert same[0] is rgb and same[1] is holes
    assert model_frame(rgb, holes, None)[0] is rgb


def test_a_model_size_generates_small_and_composes_at_the_output_resolution(tmp_path, monkeypatch):
    import numpy as np
    from scipy.ndimage import distance_transform_edt

    from r2rdreamer.completion.base import CompletionContext
    from r2rdreamer.completion.registry import completion_from_config
    from r2rdreamer.augment.config import CompletionConfig, WanConfig
    from r2rdreamer.completion.wan.sample import ChunkedSampler
    from r2rdreamer.projection.render import ENVIRONMENT, ControlFrame

    h, w = 32, 48
    rng = np.random.default_rng(3)
    holes = np.zeros((h, w), bool)
    holes[8:20, 10:30] = True
    rgb = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    rgb[holes] = 0
    frames = [ControlFrame(rgb=rgb, unmasked=rgb, holes=holes, depth=np.ones((h, w), np.float32),
                           label=np.full((h, w), ENVIRONMENT, np.int16))] * 5
    seen = []
    real = ChunkedSampler.__call__

    def spy(self, pairs):
        pairs = list(pairs)
        seen.extend(c.shape for c, _ in pairs)
        return real(self, iter(pairs))

    monkeypatch.setattr(ChunkedSampler, "__call__", spy)
    config = CompletionConfig(feather=1, wan=WanConfig(checkpoint=str(_small_checkpoint(tmp_path)), steps=1, chunk=5,
                                                      size=(24, 16)))
    out = list(completion_from_config("wan", config).complete(iter(frames), CompletionContext()))
    assert seen == [(16, 24, 3)] * 5  # the model ran at [width, height] = [24, 16]
    assert len(out) == 5 and all(f.shape == (h, w, 3) for f in out)
    far = distance_transform_edt(~holes) > 2  # beyond the 1-px blend: every known pixel at full resolution
    assert all((f[far] == rgb[far]).all() for f in out)
    seen.clear()  # no size given: the checkpoint's own training size; a given size wins over it
    trained = str(_small_checkpoint(tmp_path, trained_size=(16, 8), name="trained"))
    for size, expected in ((None, (8, 16, 3)), ((24, 16), (16, 24, 3))):
        config = CompletionConfig(feather=1, wan=WanConfig(checkpoint=trained, steps=1, chunk=5, size=size))
        list(completion_from_config("wan", config).complete(iter(frames), CompletionContext()))
        assert seen == [expected] * 5
        seen.clear()
    with pytest.raises(ValueError, match="both positive"):
        WanConfig(size=(24, 0))
