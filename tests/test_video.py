"""The video branch: diffusion maths, metrics against scikit-image, conditioning, checkpoints, commands."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from amplify_wm.models.forward import CODES
from video_diffusion.model import (
    TEXT_MASK,
    TEXT_TOKENS,
    VIDEO,
    PerceiverResampler,
    VideoDiffusion,
    VideoDiffusionConfig,
    frame_steps,
    make_scheduler,
    prepare_frames,
    to_uint8,
    x0_from_v,
)

ROOT = Path(__file__).parent.parent
TINY = dict(
    image_size=(16, 16),
    future_frames=3,
    channels=8,
    channel_mults=[1, 2],
    layers_per_block=1,
    attention_factors=[2],
    attention_head_dim=4,
    attention_levels=1,
    attention_heads=2,
    norm_groups=4,
    cond_dim=16,
    resampler_latents=4,
    resampler_mean_latents=2,
    resampler_depth=1,
    resampler_heads=2,
    text_dim=12,
    max_text_tokens=6,
    codebook_size=20,
    code_length=5,
    code_dim=10,
)


def tiny_model(seed: int = 0, **kw) -> VideoDiffusion:
    torch.manual_seed(seed)
    model = VideoDiffusion(VideoDiffusionConfig(**{**TINY, **kw}))
    if model.config.use_motion:
        model.set_code_table(torch.randn(20, 10))
    return model.eval()


def tiny_batch(b: int = 2, tokens: int = 4, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    mask = torch.ones(b, 6, dtype=torch.bool)
    mask[:, tokens:] = False
    return {
        VIDEO: torch.rand(b, 4, 3, 16, 16, generator=g) * 2 - 1,
        TEXT_TOKENS: torch.randn(b, 6, 12, generator=g) * mask[..., None],
        TEXT_MASK: mask,
        CODES: torch.randint(0, 20, (b, 5), generator=g),
    }


# ---------------------------------------------------------------------- diffusion
def test_frames_spread_over_the_track_window_as_avdc():
    assert frame_steps(16, 7).tolist() == [0, 2, 4, 6, 9, 11, 13, 15]
    assert frame_steps(16, 4).tolist() == [0, 4, 8, 11, 15]
    with pytest.raises(ValueError, match="future_frames"):
        frame_steps(16, 16)


def test_v_target_to_x0_recovers_the_clean_sample():
    scheduler = make_scheduler(VideoDiffusionConfig(), "ddpm")
    assert scheduler.config.prediction_type == "v_prediction" and scheduler.config.num_train_timesteps == 100
    g = torch.Generator().manual_seed(0)
    x0 = torch.rand(100, 3, 2, 4, 4, generator=g) * 2 - 1
    noise = torch.randn(x0.shape, generator=g)
    t = torch.arange(100)  # every step, the almost clean and the almost pure-noise ones
    x_t = scheduler.add_noise(x0, noise, t)
    v = scheduler.get_velocity(x0, noise, t)
    torch.testing.assert_close(x0_from_v(scheduler, x_t, v, t), x0, atol=1e-5, rtol=0)
    # The v target of the wrong sample does not give it back.
    assert not torch.allclose(x0_from_v(scheduler, x_t, torch.zeros_like(v), t), x0, atol=1e-2)


@pytest.mark.parametrize("sampler,steps", [("ddpm", 100), ("ddim", 10)])
def test_an_untrained_residual_model_samples_the_first_frame_and_a_plain_one_does_not(sampler, steps):
    """``target: residual``: the UNet's x0 output starts at zero, so sampling gives r = 0 at the last
    step and the frames are the first frame repeated, whatever the noise and guidance."""
    batch = tiny_batch()
    first = batch[VIDEO][:, 0]
    want = first[:, None].expand(-1, 3, -1, -1, -1)
    residual = tiny_model(target="residual")
    for guidance, seed in ((1.0, 0), (3.0, 1)):
        out = residual.sample(batch, first, sampler, steps, guidance, torch.Generator().manual_seed(seed))
        torch.testing.assert_close(out, want, atol=1e-5, rtol=0)
    plain = tiny_model()  # AVDC's target: an untrained model samples noise, not the first frame
    out = plain.sample(batch, first, sampler, steps, 1.0, torch.Generator().manual_seed(0))
    assert (out - want).abs().mean() > 0.1


def test_the_residual_target_is_the_halved_difference_from_the_first_frame_and_its_loss_falls():
    model = tiny_model(target="residual")
    batch = tiny_batch()
    video = batch[VIDEO]
    future = video[:, 1:].permute(0, 2, 1, 3, 4)  # (b 3 f h w)
    r = model.to_target(future, video[:, 0])
    torch.testing.assert_close(r, (future - video[:, :1].permute(0, 2, 1, 3, 4)) / 2)
    assert r.abs().max() <= 1  # within the scheduler's x0 clipping range
    torch.testing.assert_close(model.from_target(r, video[:, 0]), future)
    # The zero-initialised output still learns: a few steps on one batch lower the loss.
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for step in range(30):
        torch.manual_seed(step % 3)  # the same few timesteps and noises, so the loss is comparable
        loss, _ = model(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss))
    assert np.mean(losses[-3:]) < 0.7 * np.mean(losses[:3])


def test_classifier_free_guidance_weights_one_and_zero():
    model = tiny_model()
    batch = tiny_batch()
    first = batch[VIDEO][:, 0]
    x_t = torch.randn(2, 3, 3, 16, 16)
    t = torch.tensor([10, 70])
    with torch.no_grad():
        ctx = model.context(batch)
        cond = model.denoise(x_t, t, first, ctx)
        uncond = model.denoise(x_t, t, first, model.null_context.expand_as(ctx))
        assert not torch.allclose(cond, uncond)
        assert torch.equal(model.guided(x_t, t, first, ctx, 1.0), cond)
        assert torch.equal(model.guided(x_t, t, first, ctx, 0.0), uncond)
        # Any other weight runs both in one batch and mixes them.
        torch.testing.assert_close(
            model.guided(x_t, t, first, ctx, 2.5), uncond + 2.5 * (cond - uncond), atol=1e-5, rtol=1e-5
        )


def test_conditioning_is_dropped_for_cfg_only_while_training():
    model = tiny_model(cond_drop_prob=0.5)
    batch = tiny_batch(b=8)
    torch.manual_seed(0)
    model.train()
    loss, _ = model(batch)
    assert torch.isfinite(loss)
    loss.backward()
    assert model.null_context.grad is not None and model.null_context.grad.abs().sum() > 0  # the null context learns
    model.zero_grad()
    model.eval()
    loss, metrics = model(batch)
    loss.backward()
    assert model.null_context.grad is None or model.null_context.grad.abs().sum() == 0  # never used in evaluation
    assert "x0_mse" in metrics


@pytest.mark.parametrize("sampler,steps", [("ddpm", 4), ("ddim", 3)])
def test_sampling_is_seeded_and_in_range(sampler, steps):
    model = tiny_model()
    batch = tiny_batch()
    run = [
        model.sample(batch, batch[VIDEO][:, 0], sampler, steps, 2.0, torch.Generator().manual_seed(s))
        for s in (0, 0, 1)
    ]
    assert run[0].shape == (2, 3, 3, 16, 16) and run[0].abs().max() <= 1
    assert torch.equal(run[0], run[1]) and not torch.equal(run[0], run[2])


def test_ddim_eta_adds_seeded_noise_and_is_ddims_alone():
    """eta 0 is the deterministic DDIM of the default; eta 1 draws DDIM's variance noise from the same
    generator (reproducible, and another path than eta 0's); DDPM takes no eta, and eta is in [0, 1]."""
    model = tiny_model()
    batch = tiny_batch()
    first = batch[VIDEO][:, 0]

    def run(eta, seed=0, sampler="ddim"):
        return model.sample(batch, first, sampler, 3, 1.0, torch.Generator().manual_seed(seed), eta=eta)

    default = model.sample(batch, first, "ddim", 3, 1.0, torch.Generator().manual_seed(0))
    assert torch.equal(run(0.0), default)
    assert torch.equal(run(1.0), run(1.0)) and not torch.allclose(run(1.0), default, atol=1e-4)
    assert not torch.equal(run(1.0), run(1.0, seed=1))
    with pytest.raises(ValueError, match="eta is DDIM's"):
        run(0.5, sampler="ddpm")
    with pytest.raises(ValueError, match=r"eta must be in \[0, 1\], got 1.5"):
        run(1.5)
    from video_diffusion.evaluate import EvalVideoConfig
    from video_diffusion.generate import GenerateConfig

    with pytest.raises(ValueError, match="eta is DDIM's"):
        EvalVideoConfig(sampler="ddpm", eta=0.3)
    with pytest.raises(ValueError, match=r"eta must be in \[0, 1\]"):
        GenerateConfig(eta=-0.1)


def test_min_snr_weights_follow_the_v_prediction_formula():
    from diffusers.training_utils import compute_snr

    model = tiny_model(cond_drop_prob=0.0)
    batch = tiny_batch(b=4)
    torch.manual_seed(3)
    loss, _ = model(batch)
    # The same draws by hand: t, then the noise; weight min(snr, 5) / (snr + 1).
    torch.manual_seed(3)
    t = torch.randint(0, 100, (4,))
    x0 = batch[VIDEO][:, 1:].permute(0, 2, 1, 3, 4)
    noise = torch.randn_like(x0)
    s = model.scheduler
    with torch.no_grad():
        pred = model.denoise(s.add_noise(x0, noise, t), t, batch[VIDEO][:, 0], model.context(batch))
    per = (pred - s.get_velocity(x0, noise, t)).pow(2).mean(dim=(1, 2, 3, 4))
    snr = compute_snr(s, t)
    torch.testing.assert_close(loss.detach(), (per * snr.clamp(max=5) / (snr + 1)).mean(), rtol=1e-5, atol=1e-7)


# ---------------------------------------------------------------------- conditioning
def test_the_resampler_takes_any_number_of_tokens_and_ignores_padding():
    torch.manual_seed(0)
    r = PerceiverResampler(16, latents=4, depth=2, heads=2, mean_latents=2).eval()  # AVDC: 64 + 4
    for n in (1, 7, 40):
        assert r(torch.randn(3, n, 16)).shape == (3, 6, 16)
    tokens = torch.randn(2, 5, 16)
    padded = torch.cat([tokens, 100 * torch.randn(2, 9, 16)], dim=1)  # padding with wild values
    mask = torch.arange(14)[None].expand(2, -1) < 5
    torch.testing.assert_close(r(padded, mask), r(tokens), atol=1e-5, rtol=0)
    with pytest.raises(ValueError, match="real token"):
        r(tokens, torch.zeros(2, 5, dtype=torch.bool))


def test_text_and_motion_tokens_of_any_length_reach_the_context():
    model = tiny_model()
    short, long = tiny_batch(tokens=2), tiny_batch(tokens=6)
    assert model.context(short).shape == model.context(long).shape == (2, 6, 16)
    other = dict(short, **{CODES: (short[CODES] + 1) % 20})
    assert not torch.allclose(model.context(short), model.context(other))  # the motion codes matter
    with pytest.raises(ValueError, match="another tokenizer"):
        model.context(dict(short, **{CODES: short[CODES] + 20}))


def test_text_only_is_one_switch():
    text_only = tiny_model(use_motion=False)
    assert not hasattr(text_only, "code_table") and not hasattr(text_only, "motion_in")
    batch = tiny_batch()
    other = dict(batch, **{CODES: (batch[CODES] + 1) % 20})
    assert torch.equal(text_only.context(batch), text_only.context(other))  # codes are not read
    no_codes = {k: v for k, v in batch.items() if k != CODES}
    assert text_only.context(no_codes).shape == (2, 6, 16)
    with pytest.raises(ValueError, match="codes"):
        tiny_model().context(no_codes)


def test_pooled_conditioning_adds_the_resamplers_mean_to_the_timestep_embedding():
    """AVDC: emb = MLP(sinusoid(t), cos first) + Linear(mean of the latents), assembled here by hand."""
    model = tiny_model(seed=3)
    unet, batch = model.unet, tiny_batch()
    t = torch.tensor([7, 93])
    context = model.context(batch)  # (b m d)
    # 1. By hand: the sinusoid, the MLP, the Linear of the latents' mean.
    half = 4  # channels 8
    freqs = torch.exp(-math.log(10000) * torch.arange(half) / half)
    sinusoid = torch.cat([torch.cos(t[:, None] * freqs), torch.sin(t[:, None] * freqs)], dim=1)
    mlp = unet.time_embedding
    emb = mlp.linear_2(F.silu(mlp.linear_1(sinusoid)))
    emb = emb + context.mean(dim=1) @ unet.cond_proj.weight.T + unet.cond_proj.bias
    torch.testing.assert_close(unet.embed(t, context), emb, atol=1e-6, rtol=0)
    # 2. That embedding is all the UNet reads of the conditioning: latents with the same mean give the
    # same frames, another mean other frames; the cross-attention ablation reads every latent.
    x = torch.randn(2, 6, 3, 16, 16)
    shuffled = context[:, torch.randperm(context.shape[1])] + torch.tensor([1.0, -1.0]).repeat(3)[None, :, None]
    torch.testing.assert_close(shuffled.mean(1), context.mean(1), atol=1e-6, rtol=0)
    with torch.no_grad():
        torch.testing.assert_close(unet(x, t, shuffled), unet(x, t, context), atol=1e-5, rtol=0)
        torch.testing.assert_close(unet.run(x, emb, context), unet(x, t, context), atol=1e-5, rtol=0)
        assert not torch.allclose(unet(x, t, context + 1), unet(x, t, context), atol=1e-3)
        cross = tiny_model(seed=3, cond_mode="cross_attention").unet
        assert cross.cond_proj is None and not torch.allclose(cross(x, t, shuffled), cross(x, t, context), atol=1e-4)


def test_the_cpu_3d_convolutions_compute_the_per_frame_ones(monkeypatch):
    """On a CPU the (2+1)-D convolutions run as Conv3d calls on (b c f h w); folded per frame they are the
    same maths."""
    import video_diffusion.unet as unet_module

    unet = tiny_model(seed=5).unet
    with torch.no_grad():  # temporal convolutions start as the identity: make them mix frames
        for m in unet.modules():
            if isinstance(m, unet_module.Temporal):
                m.conv.weight.normal_(0, 0.3)
    x = torch.randn(2, 6, 3, 16, 16)
    t, context = torch.tensor([7, 93]), torch.randn(2, 6, 16)

    def output_and_grads():
        unet.zero_grad(set_to_none=True)
        xi = x.clone().requires_grad_()
        y = unet(xi, t, context)
        (y * torch.linspace(-1, 1, y.numel()).view_as(y)).sum().backward()
        return y.detach(), xi.grad, {n: p.grad.clone() for n, p in unet.named_parameters() if p.grad is not None}

    # 1. The CPU's form never folds a convolution's frames or pixels into the batch (the resampling layers
    # are diffusers' 2-D modules and stay per frame).
    folded = []
    for cls in (unet_module.Temporal, unet_module.PerFrame):

        def spy(self, xs, _orig=cls.folded):
            folded.append(self)
            return _orig(self, xs)

        monkeypatch.setattr(cls, "folded", spy)
    y3, gx3, gp3 = output_and_grads()
    assert folded and all(
        isinstance(m, unet_module.PerFrame) and not isinstance(m.spatial, torch.nn.Conv2d) for m in folded
    )
    # 2. Folded everywhere (the GPU's form), the same outputs and gradients.
    monkeypatch.setattr(unet_module, "as_3d", lambda xs: False)
    yf, gxf, gpf = output_and_grads()
    assert not torch.allclose(y3, x[:, :3], atol=1e-3)
    torch.testing.assert_close(y3, yf, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(gx3, gxf, atol=1e-5, rtol=1e-4)
    assert gp3.keys() == gpf.keys()
    for name in gp3:
        torch.testing.assert_close(gp3[name], gpf[name], atol=1e-4, rtol=1e-4, msg=name)


def test_text_only_equals_the_motion_model_with_its_motion_tokens_masked():
    """use_motion false is the same model without the motion tokens: with the motion model's shared
    weights it gives what the motion model gives when its motion tokens are padding."""
    motion = tiny_model(seed=4)
    text_only = tiny_model(use_motion=False)
    shared = {k: v for k, v in motion.state_dict().items() if k in text_only.state_dict()}
    assert set(text_only.state_dict()) == set(shared)  # nothing of its own
    text_only.load_state_dict(shared)
    batch = tiny_batch(tokens=3)
    c = motion.config
    text = motion.text_in(F.pad(batch[TEXT_TOKENS], (0, 0, 0, c.max_text_tokens - 6))) + motion.text_pos
    codes = motion.motion_in(F.embedding(batch[CODES], motion.code_table)) + motion.motion_pos
    tokens = torch.cat([text, 100 * codes], dim=1)  # wild motion tokens, all of them padding
    mask = torch.cat([batch[TEXT_MASK], torch.zeros(2, c.code_length, dtype=torch.bool)], dim=1)
    with torch.no_grad():
        masked = motion.resampler(tokens, mask)
        torch.testing.assert_close(text_only.context(batch), masked, atol=1e-6, rtol=0)
        x, t = torch.randn(2, 3, 3, 16, 16), torch.tensor([5, 50])
        first = batch[VIDEO][:, 0]
        torch.testing.assert_close(
            text_only.denoise(x, t, first, text_only.context(batch)),
            motion.denoise(x, t, first, masked),
            atol=1e-5,
            rtol=0,
        )  # float rounding of the UNet


def test_the_avdc_preset_has_avdcs_parameter_count():
    """AVDC's UnetMW (flow-diffusion/AVDC 176fbe1) counted by instantiating it: 201,087,649, of which
    the UNet without its text resampler 193,175,969 and the resampler's Linear 262,656."""
    from amplify_wm.config import load_config
    from video_diffusion.train import TrainVideoConfig

    cfg = load_config(TrainVideoConfig, ROOT / "configs/video/avdc.yaml").model
    assert cfg.image_size == (128, 128) and cfg.future_frames == 7 and cfg.widths == [128, 256, 384, 512, 640]
    with torch.device("meta"):  # shapes only: no 200M-parameter allocation in the test suite
        text_only = VideoDiffusion(dataclasses.replace(cfg, use_motion=False))
        motion = VideoDiffusion(dataclasses.replace(cfg, code_dim=128))  # the experiments tokenizer's width
    unet = sum(p.numel() for p in text_only.unet.parameters())
    assert unet == 193_175_969 + 262_656  # AVDC's UNet + the Linear from the pooled latents: exactly
    for model in (text_only, motion):
        total = sum(p.numel() for p in model.parameters())
        assert abs(total / 201_087_649 - 1) < 0.10, total
    widths = [blk.conv1.spatial.out_channels for level in text_only.unet.down for blk in level.blocks]
    assert widths == [128, 128, 256, 256, 384, 384, 512, 512, 640, 640]
    attention = [len(level.attentions or []) for level in text_only.unet.down]
    assert attention == [0, 0, 0, 2, 2]  # factors 8 and 16 (the 16 x 16 and 8 x 8 maps at 128 px)
    assert not any("temporal" in n and "attn" in n for n, _ in text_only.named_parameters())


def test_checkpoints_of_the_diffusers_unet_still_load(tmp_path):
    """A model saved before the avdc UNet existed (no `unet` in its config) is diffusers' UNet3D."""
    import json

    old = tiny_model(seed=5, unet="diffusers_3d", resampler_mean_latents=0)
    old.save_pretrained(tmp_path / "old")
    meta = json.loads((tmp_path / "old/config.json").read_text())
    for field in ("unet", "resampler_mean_latents", "attention_factors", "attention_head_dim"):
        del meta["config"][field]
    (tmp_path / "old/config.json").write_text(json.dumps(meta))
    loaded = VideoDiffusion.from_pretrained(tmp_path / "old")
    assert loaded.config.unet == "diffusers_3d"
    batch = tiny_batch()
    outs = [
        m.sample(batch, batch[VIDEO][:, 0], "ddim", 2, 1.0, torch.Generator().manual_seed(0)) for m in (old, loaded)
    ]
    assert torch.equal(outs[0], outs[1])


def test_bad_configs_are_refused_with_the_value():
    with pytest.raises(ValueError, match="norm_groups 32"):
        VideoDiffusionConfig(channels=8, norm_groups=32)
    with pytest.raises(ValueError, match="divisible by 16"):
        VideoDiffusionConfig(image_size=(120, 120))
    with pytest.raises(ValueError, match="cond_mode"):
        VideoDiffusionConfig(cond_mode="film")


def test_frames_are_prepared_one_way():
    frames = torch.randint(0, 256, (2, 5, 64, 48, 3), dtype=torch.uint8)
    x = prepare_frames(frames, (32, 24))
    assert x.shape == (2, 5, 3, 32, 24) and x.min() >= -1 and x.max() <= 1
    assert torch.equal(prepare_frames(frames[0, 0], (64, 48)), frames[0, 0].permute(2, 0, 1).float() / 127.5 - 1)
    with pytest.raises(ValueError, match="uint8"):
        prepare_frames(frames.float(), (32, 24))


# ---------------------------------------------------------------------- checkpoints
def test_save_then_load_is_exact(tmp_path):
    from amplify_wm.pretrained import CheckpointError

    model = tiny_model(seed=1)
    model.save_pretrained(tmp_path / "m")
    loaded = VideoDiffusion.from_pretrained(tmp_path / "m")
    a, b = model.state_dict(), loaded.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    batch = tiny_batch()
    outs = [
        m.sample(batch, batch[VIDEO][:, 0], "ddim", 2, 1.5, torch.Generator().manual_seed(0)) for m in (model, loaded)
    ]
    assert torch.equal(outs[0], outs[1])
    with pytest.raises(CheckpointError, match="not a 'forward'"):
        from amplify_wm.models.forward import ForwardModel

        ForwardModel.from_pretrained(tmp_path / "m")


# ---------------------------------------------------------------------- metrics
def test_psnr_and_ssim_equal_scikit_image_per_frame():
    import skimage.metrics as metrics

    peak_signal_noise_ratio, structural_similarity = metrics.peak_signal_noise_ratio, metrics.structural_similarity

    from video_diffusion.metrics import psnr, ssim

    g = torch.Generator().manual_seed(0)
    target = torch.rand(3, 4, 3, 24, 20, generator=g, dtype=torch.float64)
    pred = (target + 0.15 * torch.randn(target.shape, generator=g, dtype=torch.float64)).clamp(0, 1)
    want_p = np.zeros(3)
    want_s = np.zeros(3)
    for b in range(3):
        for t in range(4):
            x, y = pred[b, t].permute(1, 2, 0).numpy(), target[b, t].permute(1, 2, 0).numpy()
            want_p[b] += peak_signal_noise_ratio(y, x, data_range=1) / 4
            want_s[b] += (
                structural_similarity(
                    y, x, channel_axis=-1, data_range=1, gaussian_weights=True, sigma=1.5, use_sample_covariance=False
                )
                / 4
            )
    np.testing.assert_allclose(psnr(pred, target).numpy(), want_p, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ssim(pred, target).numpy(), want_s, rtol=0, atol=1e-10)
    # float32 inputs give the same values (computed in float64).
    np.testing.assert_allclose(ssim(pred.float(), target.float()).numpy(), want_s, atol=1e-6)
    with pytest.raises(ValueError, match="one shape"):
        psnr(pred[:, :2], target)


def test_sharpness_is_the_laplacian_energy_of_scikit_image_relative_to_the_real_frames():
    """Generated over real Laplacian energy per clip; blurring lowers it, noise raises it, a flat target is nan."""
    from skimage.filters import gaussian, laplace

    from video_diffusion.metrics import sharpness

    g = torch.Generator().manual_seed(0)
    target = torch.rand(2, 3, 3, 20, 18, generator=g, dtype=torch.float64)
    pred = (target + 0.1 * torch.randn(target.shape, generator=g, dtype=torch.float64)).clamp(0, 1)

    def energy(clip: torch.Tensor) -> float:  # (t 3 h w): skimage's Laplacian per frame and channel, inside the border
        return sum(float((laplace(ch.numpy())[1:-1, 1:-1] ** 2).sum()) for frame in clip for ch in frame)

    want = [energy(pred[b]) / energy(target[b]) for b in range(2)]
    np.testing.assert_allclose(sharpness(pred, target).numpy(), want, rtol=1e-12)
    assert torch.allclose(sharpness(target, target), torch.ones(2, dtype=torch.float64))
    blurred = torch.from_numpy(np.stack([[gaussian(ch.numpy(), sigma=1.0) for ch in frame] for frame in target[0]]))[
        None
    ]
    assert sharpness(blurred, target[:1])[0] < 0.5 < 1 < sharpness(pred, target)[0]
    assert torch.isnan(sharpness(pred, torch.full_like(target, 0.5))).all()


def test_lpips_wiring_with_a_random_backbone_for_tests_only(tmp_path):
    """A RANDOMLY INITIALISED AlexNet backbone: these values test the wiring, they are no LPIPS scores."""
    import torchvision

    from video_diffusion.metrics import LPIPS

    torch.manual_seed(0)
    metric = LPIPS(random_backbone=True)
    g = torch.Generator().manual_seed(1)
    x = torch.rand(2, 3, 3, 32, 32, generator=g)
    y = torch.rand(2, 3, 3, 32, 32, generator=g)
    d = metric(x, y)
    assert d.shape == (2,) and (d > 0).all()
    assert torch.equal(metric(x, x), torch.zeros(2, dtype=torch.float64))
    # Per clip: the mean over frames of the package's own distance on [-1, 1] inputs.
    direct = metric.net(x[1] * 2 - 1, y[1] * 2 - 1).flatten().double().mean()
    torch.testing.assert_close(d[1], direct)
    # A backbone file in torchvision's layout is loaded into lpips' slices (here a random AlexNet).
    state = torchvision.models.alexnet(weights=None).state_dict()
    path = tmp_path / "alexnet-owt-7be5be79.pth"
    torch.save(state, path)
    loaded = LPIPS(weights_path=path)
    assert torch.equal(loaded.net.net.slice1[0].weight, state["features.0.weight"])
    assert torch.equal(loaded.net.net.slice5.state_dict()["10.bias"], state["features.10.bias"])
    assert not torch.equal(metric.net.net.slice1[0].weight, state["features.0.weight"])  # it was not there before


def test_lpips_is_unavailable_without_the_local_weights(tmp_path):
    from amplify_wm.models.encoders import WeightsUnavailable
    from video_diffusion.metrics import ALEXNET_FILE, LPIPS, lpips_or_reason

    missing = tmp_path / ALEXNET_FILE
    with pytest.raises(WeightsUnavailable, match=ALEXNET_FILE):
        LPIPS(weights_path=missing)
    metric, reason = lpips_or_reason(missing)
    assert metric is None and str(missing) in reason


# ---------------------------------------------------------------------- commands
def _forward_on(tok_dir: Path, image_size: tuple[int, int]):
    """A tiny forward model (random weights, a trainable 8-wide CNN at ``image_size``) on the 4 x 4-level
    tokenizer in ``tok_dir``: its code table and fingerprint."""
    from amplify_wm.models.forward import ConditioningConfig, ForwardConfig, ForwardModel
    from amplify_wm.models.tokenizer import MotionTokenizer
    from amplify_wm.pretrained import fingerprint

    cond = ConditioningConfig(
        image_size=image_size, vision_arch="cnn", vision_weights="none", vision_frozen=False, vision_width=8
    )
    fwd = ForwardModel(
        ForwardConfig(
            cond=cond,
            codebook_size=16,
            code_length=15,
            hidden=16,
            layers=1,
            heads=2,
            code_dim=16,
            tokenizer_path=str(tok_dir),
            tokenizer_fingerprint=fingerprint(tok_dir),
        )
    )
    fwd.set_code_table(MotionTokenizer.from_pretrained(tok_dir).code_table())
    return fwd


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    """A tokenizer, a forward model on it and a motion video model (random weights), saved as the commands save them."""
    from amplify_wm.models.tokenizer import MotionTokenizer, TokenizerConfig
    from amplify_wm.pretrained import fingerprint

    root = tmp_path_factory.mktemp("stack")
    text = {"name": "minilm", "path": None, "max_length": 32}
    data = {"image_size": [32, 32], "views": ["corner"]}
    torch.manual_seed(0)
    dirs = {}
    for name in ("tokenizer", "other_tokenizer"):
        tok = MotionTokenizer(TokenizerConfig(hidden=16, heads=2, image_size=(32, 32), fsq_levels=[4, 4]))
        dirs[name] = tok.save_pretrained(root / name)
    fp = fingerprint(dirs["tokenizer"])
    for name, tok_dir in (("forward", "tokenizer"), ("other_forward", "other_tokenizer")):
        fwd = _forward_on(dirs[tok_dir], image_size=(32, 32))
        dirs[name] = fwd.save_pretrained(root / name, extra={"data": data, "text": text})
    cfg = VideoDiffusionConfig(
        **{
            **TINY,
            "text_dim": 384,
            "max_text_tokens": 32,
            "codebook_size": 16,
            "code_length": 15,
            "code_dim": 16,
            "image_size": (16, 16),
        },
        tokenizer_path=str(dirs["tokenizer"]),
        tokenizer_fingerprint=fp,
    )
    video = VideoDiffusion(cfg)
    video.set_code_table(MotionTokenizer.from_pretrained(dirs["tokenizer"]).code_table())
    dirs["video"] = video.save_pretrained(root / "video", extra={"data": data, "text": text})
    from PIL import Image

    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)).save(root / "first.png")
    Image.fromarray(rng.integers(0, 256, (48, 32, 3), dtype=np.uint8)).save(root / "wrong_size.png")
    Image.fromarray(rng.integers(0, 256, (32, 32, 4), dtype=np.uint8), mode="RGBA").save(root / "rgba.png")
    dirs["root"] = root
    return dirs


def _read_video(path: Path) -> np.ndarray:
    import imageio.v3 as iio

    if path.suffix == ".gif":
        return iio.imread(path, index=None)  # (t h w c)
    import cv2

    cap, frames = cv2.VideoCapture(str(path)), []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return np.stack(frames)


@pytest.mark.parametrize("suffix,segments,tracks", [(".gif", 2, True), (".mp4", 1, False)])
def test_generate_writes_a_playable_video_of_the_right_size_and_length(stack, tmp_path, suffix, segments, tracks):
    from video_diffusion.generate import GenerateConfig, generate

    out = tmp_path / f"clip{suffix}"
    result = generate(
        GenerateConfig(
            checkpoint=str(stack["video"]),
            forward=str(stack["forward"]),
            image=str(stack["root"] / "first.png"),
            prompt="open the door",
            out=str(out),
            segments=segments,
            steps=2,
            tracks=tracks,
            scale=2,
            cache_dir=str(tmp_path),
        )
    )
    frames = _read_video(out)
    assert len(frames) == result["frames"] == 1 + segments * 3  # the first frame, then 3 per segment
    assert frames.shape[1:3] == (32, 64 if tracks else 32)  # 16 px x scale 2, tracks panel beside it
    assert len(result["codes"]) == segments
    if suffix == ".gif":  # the generated frames differ from the given one
        assert not np.array_equal(frames[0], frames[-1])


def test_generate_refuses_bad_inputs_with_clear_errors(stack, tmp_path):
    from amplify_wm.errors import InputError, InputNotFound
    from amplify_wm.pretrained import CheckpointError
    from video_diffusion.generate import GenerateConfig, generate

    base = dict(
        checkpoint=str(stack["video"]),
        forward=str(stack["forward"]),
        image=str(stack["root"] / "first.png"),
        prompt="open the door",
        out=str(tmp_path / "x.gif"),
        steps=1,
        cache_dir=str(tmp_path),
    )
    cases = [
        (dict(image=str(stack["root"] / "wrong_size.png")), InputError, "48x32"),
        (dict(image=str(stack["root"] / "rgba.png")), InputError, "RGBA"),
        (dict(image=str(tmp_path / "none.png")), InputNotFound, "not found"),
        (dict(prompt="  "), InputError, "prompt is empty"),
        (dict(out=str(tmp_path / "x.avi")), InputError, ".gif"),
        (
            dict(checkpoint=str(stack["forward"])),
            CheckpointError,
            "holds a 'forward' model, not a 'video_diffusion' model",
        ),
        (dict(checkpoint=str(tmp_path)), CheckpointError, "no config.json"),
        (dict(forward=str(stack["other_forward"])), CheckpointError, "codes of tokenizer"),
        (dict(forward=str(stack["tokenizer"])), CheckpointError, "holds a 'tokenizer' model, not a 'forward' model"),
    ]
    for change, error, message in cases:
        with pytest.raises(error, match=message):
            generate(GenerateConfig(**{**base, **change}))
    assert not (tmp_path / "x.gif").exists()  # nothing half-written


def test_train_config_derives_and_refuses_conflicts(stack):
    from amplify_wm.config import ConfigError
    from amplify_wm.data.dataset import DataConfig
    from amplify_wm.models.tokenizer import load_tokenizer
    from video_diffusion.train import TrainVideoConfig, resolve_model_config

    data = DataConfig(views=["corner", "corner2"], view_samples=True)
    tok = load_tokenizer(stack["tokenizer"])
    cfg = TrainVideoConfig(data=data, tokenizer=str(stack["tokenizer"]))
    m = resolve_model_config(cfg, 384, tok)
    assert (m.codebook_size, m.code_length, m.code_dim, m.tokenizer_fingerprint) == (16, 15, 16, tok[1])
    with pytest.raises(ConfigError, match="one view per sample"):
        resolve_model_config(dataclasses.replace(cfg, data=DataConfig(views=["corner", "corner2"])), 384, tok)
    with pytest.raises(ConfigError, match="set tokenizer null"):
        resolve_model_config(dataclasses.replace(cfg, model=VideoDiffusionConfig(use_motion=False)), 384, None)
    with pytest.raises(ConfigError, match="codebook_size"):
        resolve_model_config(dataclasses.replace(cfg, model=VideoDiffusionConfig(codebook_size=99)), 384, tok)


def test_clips_are_aligned_with_the_motion_window(mw_data, mw_tracks, tmp_path):
    from amplify_wm.data.dataset import DataConfig
    from amplify_wm.data.metaworld import MetaWorldReader
    from video_diffusion.data import VideoClips

    data = DataConfig(
        data=str(mw_data), tracks=str(mw_tracks), views=["corner", "corner2"], view_samples=True, val_fraction=0.0
    )
    from amplify_wm.data import keys
    from amplify_wm.data.dataset import WindowDataset

    instructions = sorted(set(WindowDataset(data, "train", fields=(keys.INSTRUCTION,)).instructions))
    text = {t: torch.randn(5 + 2 * j, 12) for j, t in enumerate(instructions)}  # 5 and 7 tokens
    clips = VideoClips(data, "train", (32, 32), 4, text, max_text_tokens=8)
    reader = MetaWorldReader(mw_data)
    for i in (0, len(clips) - 1):  # an episode's first window, and the last window of the last camera
        episode, slot, t = (int(x) for x in clips.windows.index[i])
        ref, view = clips.windows.refs[episode], data.views[slot]
        n = clips.lengths[episode]
        want = reader.frames(ref, view, ())[np.minimum(t + frame_steps(16, 4), n - 1)]  # the end repeats the last frame
        np.testing.assert_array_equal(clips.raw_frames(i), want)
        item = clips[i]
        assert item[VIDEO].shape == (5, 3, 32, 32) and int(item[TEXT_MASK].sum()) in (5, 7)
    # AVDC's clip: 1 + 4 frames from the window's start to the episode's last frame.
    avdc = VideoClips(data, "train", (32, 32), 4, text, max_text_tokens=8, clip="episode")
    i = int(np.flatnonzero(avdc.windows.index[:, 2] == 0)[-1])  # the last camera's first window
    episode, slot, t = (int(x) for x in avdc.windows.index[i])
    n = avdc.lengths[episode]
    frames = reader.frames(avdc.windows.refs[episode], data.views[slot], ())
    steps = np.round(np.linspace(t, n - 1, 5)).astype(int)
    assert steps[0] == t and steps[-1] == n - 1 > t + 15  # beyond the 16-step window
    np.testing.assert_array_equal(avdc.raw_frames(i), frames[steps])
    with pytest.raises(ValueError, match="clip must be"):
        VideoDiffusionConfig(clip="all")


@pytest.fixture(scope="module")
def eval_stack(stack, tmp_path_factory):
    """For `eval video` on the 128 px fixture data: a forward model at 128 px on the stack's tokenizer,
    the stack's random motion model, a copy whose motion path is zeroed (it reads codes and ignores
    them), and a text-only baseline."""
    from amplify_wm.pretrained import read_model_config

    root = tmp_path_factory.mktemp("eval_stack")
    meta = read_model_config(stack["video"])
    extra = {"data": meta["data"], "text": meta["text"]}
    torch.manual_seed(1)
    fwd = _forward_on(stack["tokenizer"], image_size=(128, 128))
    dirs = {"forward": fwd.save_pretrained(root / "forward", extra=extra), "video": stack["video"]}
    ignores = VideoDiffusion.from_pretrained(stack["video"])
    with torch.no_grad():  # every code embeds to 0: the context no longer depends on the codes
        ignores.motion_in.weight.zero_()
        ignores.motion_in.bias.zero_()
    dirs["video_ignores_codes"] = ignores.save_pretrained(root / "video_ignores_codes", extra=extra)
    text_only = VideoDiffusion(
        dataclasses.replace(ignores.config, use_motion=False, tokenizer_path="", tokenizer_fingerprint="")
    )
    dirs["text_only"] = text_only.save_pretrained(root / "text_only", extra=extra)
    dirs["cache"] = root / "cache"  # one codes / text cache for every evaluation here
    return dirs


def _eval_video(eval_stack, mw_data, mw_tracks, tmp_path, checkpoint="video", **kw) -> dict:
    """`eval video` on the fixture's 2 episodes x 2 cameras (first windows: 4 clips), DDIM-2, batches of 3 and 1."""
    from amplify_wm.data.dataset import DataConfig
    from video_diffusion.evaluate import EvalVideoConfig, eval_video

    data = DataConfig(
        data=str(mw_data), tracks=str(mw_tracks), views=["corner", "corner2"], view_samples=True, val_fraction=0.0
    )
    cfg = dict(
        checkpoint=str(eval_stack[checkpoint]),
        baseline=str(eval_stack["text_only"]),
        forward=str(eval_stack["forward"]),
        data=data,
        split="train",
        steps=2,
        batch_size=3,
        gif=False,
        cache_dir=str(eval_stack["cache"]),
        out=str(tmp_path / f"{checkpoint}.json"),
    )
    return eval_video(EvalVideoConfig(**{**cfg, **kw}))


def _clips_like_eval(data, cfg):
    """The evaluation's clips (frames only: any text states will do)."""
    from amplify_wm.data import keys
    from amplify_wm.data.dataset import WindowDataset
    from video_diffusion.data import VideoClips

    instructions = set(WindowDataset(data, "train", fields=(keys.INSTRUCTION,)).instructions)
    return VideoClips(
        data,
        "train",
        cfg.image_size,
        cfg.future_frames,
        {t: torch.zeros(1, cfg.text_dim) for t in instructions},
        cfg.max_text_tokens,
    )


def test_eval_video_controls_measure_whether_the_codes_change_the_samples(eval_stack, mw_data, mw_tracks, tmp_path):
    import imageio.v3 as iio

    # 1. A (random) model that reads its codes: the shuffled codes change the samples.
    on = _eval_video(eval_stack, mw_data, mw_tracks, tmp_path, controls=True, gif=True, gif_scale=1)
    conditions = ("text_only", "predicted_tokens", "true_tokens", "shuffled_tokens")
    assert all(on[c]["n"] == 4 for c in conditions) and on["clips"] == 4
    assert on["text_encoder"] == {"name": "minilm", "path": None, "max_length": 32}
    assert on["shuffled_tokens_minus_text_only"]["psnr"] == pytest.approx(
        on["shuffled_tokens"]["psnr"] - on["text_only"]["psnr"]
    )
    assert on["shuffled_tokens_minus_text_only"]["n"] == 4  # paired by clip
    controls, vs = on["controls"], on["vs_true_tokens"]
    assert controls["shuffled_same_task_fraction"] == 0  # half the clips away: the other task's episode
    assert controls["shuffled_token_agreement"] < 1  # the donors' codes differ
    assert set(vs) == {"predicted_tokens", "shuffled_tokens", "true_tokens_error"}
    assert vs["shuffled_tokens"]["pixel_abs_diff"] > 0 and vs["shuffled_tokens"]["n"] == 4
    # Paired per-clip differences: their mean is the difference of the means.
    for name in ("predicted_tokens", "shuffled_tokens"):
        for k in ("psnr", "ssim"):
            assert vs[name][k] == pytest.approx(on[name][k] - on["true_tokens"][k], abs=1e-9)
    assert vs["true_tokens_error"]["pixel_abs_diff"] > 0
    frames = iio.imread(on["gif"], index=None)  # real + the 4 conditions side by side
    assert frames.shape[2] == (1 + len(conditions)) * 16
    # Motion adherence: every row, the real clip tracked alike, and the copy (zero motion).
    adh = on["adherence"]
    assert set(adh) >= {"real", "copy_first_frame", *conditions}
    assert set(adh["true_tokens"]) == {"vs_true", "vs_real", "vs_codes", "minus_text_only"}
    assert "vs_codes" not in adh["text_only"] and "vs_real" not in adh["real"]
    for row in ("copy_first_frame", *conditions):
        got = adh[row]["vs_true"]
        assert 0 <= got["delta_auc"] <= 1 and got["n"] == adh["real"]["vs_true"]["n"] > 0
    paired = adh["true_tokens"]["minus_text_only"]["vs_true"]["delta_auc"]
    assert paired == pytest.approx(
        adh["true_tokens"]["vs_true"]["delta_auc"] - adh["text_only"]["vs_true"]["delta_auc"]
    )

    # The copy-first-frame row: scikit-image's PSNR of each clip's first frame, repeated, against its real frames.
    import skimage.metrics

    from amplify_wm.data.dataset import DataConfig
    from video_diffusion.evaluate import select_clips

    copy = on["copy_first_frame"]
    data = DataConfig(
        data=str(mw_data), tracks=str(mw_tracks), views=["corner", "corner2"], view_samples=True, val_fraction=0.0
    )
    cfg = VideoDiffusion.from_pretrained(eval_stack["video"]).config
    clips, want = _clips_like_eval(data, cfg), []
    for i in select_clips(clips, [0], None):
        real = ((clips[i][VIDEO].double() + 1) / 2).permute(0, 2, 3, 1).numpy()  # (1+f h w 3) in [0, 1]
        want.append(
            np.mean([skimage.metrics.peak_signal_noise_ratio(frame, real[0], data_range=1.0) for frame in real[1:]])
        )
    assert copy["n"] == 4 and copy["psnr"] == pytest.approx(np.mean(want), abs=1e-4)  # float32 frames in eval
    assert on["text_only_minus_copy_first_frame"]["psnr"] == pytest.approx(
        on["text_only"]["psnr"] - copy["psnr"], abs=1e-9
    )

    # 2. Without controls: no new condition, and the others are unchanged (the same noise).
    off = _eval_video(eval_stack, mw_data, mw_tracks, tmp_path, controls=False)
    assert "shuffled_tokens" not in off and "controls" not in off and "shuffled_tokens" not in off["vs_true_tokens"]
    for name in conditions[:3]:
        assert off[name]["psnr"] == on[name]["psnr"] and off[name]["ssim"] == on[name]["ssim"]

    # 3. A model whose motion path is zeroed ignores the codes: the samples are the same to the pixel.
    ignores = _eval_video(eval_stack, mw_data, mw_tracks, tmp_path, checkpoint="video_ignores_codes", controls=True)
    for name in ("predicted_tokens", "shuffled_tokens"):
        assert ignores["vs_true_tokens"][name]["pixel_abs_diff"] == 0.0
        assert (
            ignores["vs_true_tokens"][name]["psnr"] == 0.0 and ignores[name]["psnr"] == ignores["true_tokens"]["psnr"]
        )


def test_eval_video_scores_a_text_only_model_alone_as_beside_the_motion_model(eval_stack, mw_data, mw_tracks, tmp_path):
    """AVDC alone (a text-only --checkpoint, --baseline null): the copy and text-only rows, with the
    same noise and so the same scores as beside the motion model, without a forward model or tokenizer."""
    from amplify_wm.errors import InputError
    from amplify_wm.pretrained import CheckpointError

    for episodes in (False, True):
        both = _eval_video(eval_stack, mw_data, mw_tracks, tmp_path, episodes=episodes)
        alone = _eval_video(
            eval_stack,
            mw_data,
            mw_tracks,
            tmp_path,
            checkpoint="text_only",
            baseline=None,
            forward="/nonexistent/forward",
            episodes=episodes,
        )
        for name in ("copy_first_frame", "text_only", "text_only_minus_copy_first_frame"):
            assert alone[name]["psnr"] == both[name]["psnr"] and alone[name]["ssim"] == both[name]["ssim"]
        assert not any(k.startswith(("predicted_tokens", "true_tokens", "shuffled_tokens")) for k in alone)
        assert alone["predicted_token_accuracy"] is None and "vs_true_tokens" not in alone
    with pytest.raises(CheckpointError, match="--baseline null to score the text-only model alone"):
        _eval_video(eval_stack, mw_data, mw_tracks, tmp_path, checkpoint="text_only")
    with pytest.raises(InputError, match="--controls true needs a motion-conditioned --checkpoint"):
        _eval_video(eval_stack, mw_data, mw_tracks, tmp_path, checkpoint="text_only", baseline=None, controls=True)


def test_eval_video_controls_with_one_clip_are_skipped_and_said(eval_stack, mw_data, mw_tracks, tmp_path, caplog):
    import logging

    from video_diffusion.evaluate import shuffled_donors

    for n in (2, 3, 4, 7, 110):  # a derangement whatever n
        donors = shuffled_donors(n)
        assert sorted(donors.tolist()) == list(range(n)) and (donors != np.arange(n)).all()
    with caplog.at_level(logging.WARNING, logger="video_diffusion.evaluate"):
        result = _eval_video(eval_stack, mw_data, mw_tracks, tmp_path, controls=True, max_clips=1)
    assert "shuffled_tokens" not in result and "at least 2 clips" in result["controls"]["skipped"]
    assert "the condition is skipped" in caplog.text


def test_eval_video_whole_episodes_chains_segments_from_the_last_generated_frame(
    eval_stack, mw_data, mw_tracks, tmp_path, monkeypatch
):
    """Each segment after the first starts from the previous segment's last generated frame: in float at
    the model's size for the video model, as uint8 at the data's size for the forward model's plan; every
    condition is scored over the whole episode."""
    from video_diffusion.data import resize_uint8

    calls = []
    real_sample = VideoDiffusion.sample

    def recording(self, batch, first, *args, **kw):
        out = real_sample(self, batch, first, *args, **kw)
        calls.append((self.config.use_motion, CODES in batch, first.clone(), out.clone(), batch.get(CODES)))
        return out

    monkeypatch.setattr(VideoDiffusion, "sample", recording)
    from amplify_wm.data import keys
    from amplify_wm.models.forward import ForwardModel

    plans, real_generate = [], ForwardModel.generate

    def planning(self, batch, *args, **kw):
        plans.append(batch[keys.IMAGES].clone())
        return real_generate(self, batch, *args, **kw)

    monkeypatch.setattr(ForwardModel, "generate", planning)
    result = _eval_video(
        eval_stack, mw_data, mw_tracks, tmp_path, episodes=True, controls=True, gif=True, gif_scale=1, batch_size=4
    )
    conditions = ("copy_first_frame", "text_only", "predicted_tokens", "true_tokens", "shuffled_tokens")
    assert result["mode"] == "episodes" and result["episodes"] == 4 and result["segments_per_episode"] == 2
    assert result["text_encoder"]["name"] == "minilm"  # the encoder the models were trained with, named
    assert all(result[c]["n"] == 4 and set(result[c]["per_segment_psnr"]) == {"0", "1"} for c in conditions)
    assert result["frames_scored_per_episode"] == 2 * 3  # 2 segments x 3 generated frames (21-frame episodes)
    # 5 model conditions... 4 here (copy has no model) x 2 segments, batch of 4 episodes each call.
    assert len(calls) == 4 * 2
    for (_, _, first0, out0, _), (_, _, first1, _, _) in zip(calls[0::2], calls[1::2]):
        assert torch.equal(first1, out0[:, -1]) and not torch.equal(first1, first0)  # no uint8 round trip
    # The forward model plans segment 1 from predicted_tokens' last generated frame of segment 0.
    _, _, _, out0, codes0 = calls[2]  # text_only's 2 calls, then predicted_tokens' segment 0
    assert codes0.shape == (4, 15) and len(plans) == 2  # one plan per segment
    last = np.stack([resize_uint8(to_uint8(o[-1]), (128, 128)) for o in out0])
    assert torch.equal(plans[-1][:, 0].cpu(), torch.from_numpy(last))
    assert result["predicted_tokens_minus_copy_first_frame"]["psnr"] == pytest.approx(
        result["predicted_tokens"]["psnr"] - result["copy_first_frame"]["psnr"], abs=1e-9
    )
    # Per-episode PSNRs pair runs on the same episodes; sharpness is scored for every condition.
    for c in conditions:
        assert len(result[c]["psnr_per_sample"]) == 4
        assert np.mean(result[c]["psnr_per_sample"]) == pytest.approx(result[c]["psnr"], abs=1e-9)
        assert result[c]["sharpness"] > 0
    frames = iio_frames(result["gif"])
    assert frames.shape[0] == 1 + 6 and frames.shape[2] == (1 + len(conditions)) * 16
    with pytest.raises(ValueError, match="segments"):
        from video_diffusion.generate import GenerateConfig

        GenerateConfig(segments=0)


def iio_frames(path) -> np.ndarray:
    import imageio.v3 as iio

    return iio.imread(path, index=None)


def test_the_report_says_when_the_video_model_is_no_better_than_copying_the_first_frame(tmp_path):
    from video_diffusion.main_job import sections

    row = {"psnr": 16.5, "psnr_sem": 0.3, "ssim": 0.2, "ssim_sem": 0.01, "lpips": None, "n": 11}
    result = {
        "clips": 11,
        "seeds": 1,
        "image_size": [32, 32],
        "frames_scored_per_clip": 4,
        "sampler": "ddim",
        "steps": 10,
        "guidance": 1.0,
        "predicted_token_accuracy": 0.1,
        "lpips_available": True,
        "copy_first_frame": {**row, "psnr": 24.25},
        "text_only": row,
        "predicted_tokens": row,
    }
    (section,) = sections(result, tmp_path)
    assert section.tables[0].rows[0][0].startswith("copy the first frame")
    assert any("7.75 dB below copying the first frame" in t for t in section.text)
    better = dict(result, text_only={**row, "psnr": 25.0})
    assert not any("below copying" in t for t in sections(better, tmp_path)[0].text)
    # The report names the text encoder the evaluation's models read (recorded, resolved, in the checkpoint).
    assert any(
        "all-MiniLM-L6-v2" in t
        for t in sections(dict(result, text_encoder={"name": "minilm", "path": None, "max_length": 32}), tmp_path)[
            0
        ].text
    )
    assert any(
        "T5 token states (/w/t5, the paper" in t
        for t in sections(dict(result, text_encoder={"name": "t5", "path": "/w/t5"}), tmp_path)[0].text
    )
    # The learning curves are this run's two models', not a replaced run's kept beside them.
    for name in ("motion", "text_only", "motion.previous"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "learning_curves.png").write_bytes(b"png")
    captions = [f.caption for f in sections(result, tmp_path)[0].figures]
    assert captions == ["video model (motion): learning curves", "video model (text_only): learning curves"]


# ---------------------------------------------------------------------- the pipeline
def test_the_pipeline_gives_the_samples_of_the_direct_model_calls_for_the_same_seed(stack, tmp_path):
    """Segment 0 is the forward model's plan then the video model's sample, drawn from one generator in that
    order (the code path of `generate` before the pipeline); segment 1 plans from the last generated frame
    at the data's size and samples from it in float at the model's size."""
    from amplify_wm.data import keys
    from amplify_wm.models.forward import TEXT_EMB
    from video_diffusion.data import resize_uint8
    from video_diffusion.pipeline import VideoPipeline

    pipe = VideoPipeline.from_pretrained(str(stack["video"]), forward=str(stack["forward"]), cache_dir=str(tmp_path))
    image = np.asarray(__import__("PIL.Image", fromlist=["Image"]).open(stack["root"] / "first.png"))
    out = pipe(image, "open the door", num_inference_steps=3, segments=2, generator=torch.Generator().manual_seed(5))
    assert out.frames.shape == (1 + 2 * 3, 16, 16, 3) and out.frames.dtype == np.uint8
    assert len(out.plans) == 2 and out.plans[0].shape == (15,) and out.tracks[0].shape == (16, 400, 2)
    # The same by hand.
    gen = torch.Generator().manual_seed(5)
    text, emb = pipe.encode_prompt("open the door")
    first = prepare_frames(torch.from_numpy(image), (16, 16))[None]
    frame, want, plans = image, [to_uint8(first)], []
    for _ in range(2):
        codes = pipe.forward.generate({keys.IMAGES: torch.from_numpy(frame)[None, None], TEXT_EMB: emb}, generator=gen)
        clip = pipe.video.sample({**text, CODES: codes}, first, "ddim", 3, 1.0, gen)
        want.append(to_uint8(clip[0]))
        plans.append(codes[0])
        first, frame = clip[:, -1], resize_uint8(to_uint8(clip[0, -1]), (32, 32))
    np.testing.assert_array_equal(out.frames, np.concatenate(want))
    assert all(torch.equal(a, b) for a, b in zip(out.plans, plans))
    # A text-only model needs no forward model; the same seed gives the same frames.
    text_only = VideoDiffusion(dataclasses.replace(pipe.video.config, use_motion=False)).eval()
    bare = VideoPipeline(text_only, pipe.text, pipe.frame_size)
    a, b = (bare(image, "open the door", 2, generator=torch.Generator().manual_seed(1)).frames for _ in range(2))
    np.testing.assert_array_equal(a, b)
    assert bare(image, "open the door", 2).plans == []


def test_the_pipeline_refuses_bad_inputs_in_one_line(stack, tmp_path):
    from amplify_wm.errors import InputError
    from video_diffusion.pipeline import VideoPipeline

    with pytest.raises(InputError, match="conditioned on motion codes: pass forward="):
        VideoPipeline.from_pretrained(str(stack["video"]), cache_dir=str(tmp_path))
    pipe = VideoPipeline.from_pretrained(str(stack["video"]), forward=str(stack["forward"]), cache_dir=str(tmp_path))
    with pytest.raises(InputError, match="needs its forward model"):
        VideoPipeline(pipe.video, pipe.text, pipe.frame_size)
    image = np.zeros((32, 32, 3), np.uint8)
    cases = [
        ((np.zeros((48, 32, 3), np.uint8), "open"), {}, "48x32 .* the models take 32x32"),
        ((image.astype(np.float32), "open"), {}, "uint8 RGB"),
        ((image, "  "), {}, "prompt is empty"),
        ((image, "open"), {"segments": 0}, "segments must be an integer >= 1"),
    ]
    for args, kw, match in cases:
        with pytest.raises(InputError, match=match) as err:
            pipe(*args, **kw)
        assert "\n" not in str(err.value)


# ---------------------------------------------------------------------- tracks as geometry (geometry: warp)
def _shifted_grid(b: int, f: int, rows_px: float, cols_px: float, size: int) -> torch.Tensor:
    """(b f n 2) the 20 x 20 grid moved by a uniform (rows_px, cols_px) pixel shift on a size x size frame."""
    from amplify_wm.tracks.grid import grid_points

    start = torch.from_numpy(grid_points(20))
    shift = torch.tensor([rows_px, cols_px]) * 2 / size  # pixels -> normalised units
    return (start + shift).expand(b, f, -1, -1).clone()


def test_the_warp_moves_the_first_frame_along_the_tracks():
    """No motion gives the first frame back; a uniform shift of whole pixels moves it by exactly that; a shift
    of half the grid moves only that half."""
    from video_diffusion.model import warp_first

    first = torch.rand(2, 3, 16, 16) * 2 - 1
    np.testing.assert_allclose(
        warp_first(first, _shifted_grid(2, 3, 0, 0, 16)).numpy(),
        first[:, :, None].expand(-1, -1, 3, -1, -1).numpy(),
        atol=1e-5,
    )
    moved = warp_first(first, _shifted_grid(2, 3, 2, 3, 16))  # content moves 2 px down, 3 px right
    np.testing.assert_allclose(moved[:, :, 1, 2:, 3:].numpy(), first[:, :, :-2, :-3].numpy(), atol=1e-5)
    tracks = _shifted_grid(1, 1, 0, 0, 16)
    tracks[:, :, :200, 1] += 4 * 2 / 16  # the top 10 grid rows move 4 px right
    half = warp_first(first[:1], tracks)[0, :, 0]
    np.testing.assert_allclose(half[:, :6, 4:].numpy(), first[0, :, :6, :-4].numpy(), atol=1e-5)
    np.testing.assert_allclose(half[:, 10:].numpy(), first[0, :, 10:].numpy(), atol=1e-5)
    with pytest.raises(ValueError, match="square grid"):
        warp_first(first, torch.zeros(2, 3, 10, 2))


def test_the_warp_switch_feeds_the_warped_frame_and_drops_it_with_the_condition():
    from video_diffusion.model import PLAN_TRACKS

    model = tiny_model(geometry="warp", target="residual")
    assert model.unet.conv_in.spatial.in_channels == 9 and tiny_model().unet.conv_in.spatial.in_channels == 6
    batch = {**tiny_batch(), PLAN_TRACKS: _shifted_grid(2, 3, 1, 2, 16)}
    with torch.no_grad():  # the UNet sees the warp: other tracks, other samples
        a = model.sample(batch, batch[VIDEO][:, 0], "ddim", 3, generator=torch.Generator().manual_seed(0))
        torch.nn.init.normal_(model.unet.conv_out.spatial.weight, std=0.1)
        b = model.sample(batch, batch[VIDEO][:, 0], "ddim", 3, generator=torch.Generator().manual_seed(0))
        still = {**batch, PLAN_TRACKS: _shifted_grid(2, 3, 0, 0, 16)}
        c = model.sample(still, batch[VIDEO][:, 0], "ddim", 3, generator=torch.Generator().manual_seed(0))
        # the unconditional pass (guidance 0) is the null context with the unwarped frame: the tracks do not matter
        u1 = model.sample(batch, batch[VIDEO][:, 0], "ddim", 3, 0.0, torch.Generator().manual_seed(0))
        u2 = model.sample(still, batch[VIDEO][:, 0], "ddim", 3, 0.0, torch.Generator().manual_seed(0))
    torch.testing.assert_close(a, batch[VIDEO][:, :1].expand(-1, 3, -1, -1, -1).clamp(-1, 1))  # untrained: the copy
    assert not torch.allclose(b, c)
    torch.testing.assert_close(u1, u2)
    model.train()
    loss, _ = model(batch)
    loss.backward()
    assert torch.isfinite(loss) and model.unet.conv_in.spatial.weight.grad[:, 6:].abs().sum() > 0
    with pytest.raises(ValueError, match="needs 'plan_tracks'"):
        model.eval().sample(tiny_batch(), batch[VIDEO][:, 0], "ddim", 2)
    bad = {**batch, PLAN_TRACKS: batch[PLAN_TRACKS].clone().fill_(float("nan"))}
    with pytest.raises(ValueError, match="NaN"):
        model.sample(bad, batch[VIDEO][:, 0], "ddim", 2)
    with pytest.raises(ValueError, match="needs use_motion true"):
        VideoDiffusionConfig(**TINY, geometry="warp", use_motion=False)
    with pytest.raises(ValueError, match="needs clip window"):
        VideoDiffusionConfig(**TINY, geometry="warp", clip="episode")
    with pytest.raises(ValueError, match="geometry must be"):
        VideoDiffusionConfig(**TINY, geometry="flow")


def test_the_warp_pipeline_decodes_the_plans_to_the_tracks_the_model_warps_along(stack, tmp_path):
    """The pipeline gives the warp model the tracks its planned codes decode to, at the frames' steps: the same
    samples as calling the model with them by hand."""
    from amplify_wm.data import keys
    from amplify_wm.models.forward import TEXT_EMB
    from amplify_wm.models.tokenizer import MotionTokenizer
    from video_diffusion.data import decode_codes
    from video_diffusion.model import PLAN_TRACKS
    from video_diffusion.pipeline import VideoPipeline

    base = VideoPipeline.from_pretrained(str(stack["video"]), forward=str(stack["forward"]), cache_dir=str(tmp_path))
    torch.manual_seed(3)
    video = VideoDiffusion(dataclasses.replace(base.video.config, geometry="warp")).eval()
    video.set_code_table(MotionTokenizer.from_pretrained(stack["tokenizer"]).code_table())
    pipe = VideoPipeline(video, base.text, base.frame_size, base.forward, base.forward_text, base.tokenizer)
    image = np.asarray(__import__("PIL.Image", fromlist=["Image"]).open(stack["root"] / "first.png"))
    out = pipe(image, "open the door", num_inference_steps=2, generator=torch.Generator().manual_seed(5))
    gen = torch.Generator().manual_seed(5)
    text, emb = pipe.encode_prompt("open the door")
    codes = pipe.forward.generate({keys.IMAGES: torch.from_numpy(image)[None, None], TEXT_EMB: emb}, generator=gen)
    tracks = decode_codes(pipe.tokenizer, codes)[:, torch.from_numpy(frame_steps(16, 3)[1:])]
    assert tracks.shape == (1, 3, 400, 2)
    first = prepare_frames(torch.from_numpy(image), (16, 16))[None]
    clip = video.sample({**text, CODES: codes, PLAN_TRACKS: tracks}, first, "ddim", 2, 1.0, gen)
    np.testing.assert_array_equal(out.frames[1:], to_uint8(clip[0]))
    np.testing.assert_allclose(out.tracks[0], decode_codes(pipe.tokenizer, codes)[0].numpy())


def test_the_warp_clips_read_the_decoded_true_codes_from_disk(mw_data, mw_tracks, tmp_path, stack):
    """Training clips of a warp model carry the tracks the window's true codes decode to (what the pipeline
    gives it for the true codes), cached once as float16 and read per clip."""
    from amplify_wm.data import keys
    from amplify_wm.data.dataset import DataConfig, WindowDataset
    from amplify_wm.data.inputs import encode_codes
    from amplify_wm.models.tokenizer import MotionTokenizer
    from video_diffusion.data import decode_codes, make_clips
    from video_diffusion.model import PLAN_TRACKS

    class Text:  # the text cache's interface: token states per instruction
        def get(self, instructions):
            return {t: torch.randn(4, 12) for t in instructions}

    tok = MotionTokenizer.from_pretrained(stack["tokenizer"]).eval()
    data = DataConfig(data=str(mw_data), tracks=str(mw_tracks), views=["corner"], val_fraction=0.0)
    cfg = VideoDiffusionConfig(**{**TINY, "codebook_size": 16, "code_length": 15, "code_dim": 16}, geometry="warp")
    clips = make_clips(data, "train", cfg, Text(), str(tmp_path), tok)
    windows = WindowDataset(data, "train", fields=(keys.TRACKS,))
    for i in (0, len(clips) - 1):
        batch = {keys.TRACKS: windows[i][keys.TRACKS][None]}
        want = decode_codes(tok, encode_codes(tok, batch))[0, frame_steps(16, 3)[1:]]
        item = clips[i]
        assert item[PLAN_TRACKS].shape == (3, 400, 2) and torch.equal(item[CODES], encode_codes(tok, batch)[0])
        torch.testing.assert_close(item[PLAN_TRACKS], want, atol=2e-3, rtol=0)  # float16 on disk
    assert len(list(tmp_path.glob("plantracks_*.h5"))) == 1
    import copy

    again = copy.deepcopy(clips.plan_tracks)  # a copy (as a DataLoader worker gets) opens its own handle
    torch.testing.assert_close(again[0], clips[0][PLAN_TRACKS])
