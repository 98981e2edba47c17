"""The tokenizer's switches beside the paper's recipe: each does what it says.

- ``focal_gamma``: the loss is (1 - p)^gamma * CE, checked against a hand computation;
- ``train_points`` / ``moving_point_fraction``: the sampler draws the stated share of moving
  points, no point twice, falls back as documented, and the loss is the CE of exactly the points
  drawn; validation always decodes every point;
- ``point_embedding: position``: embeddings are a function of position alone (permuting the
  points permutes the logits), and save/load is exact;
- ``velocity_scale`` / ``fsq_scale``: exact rescalings of the encoder's input and latent;
- ``decode``: the same weights decode the same codes by argmax or by expected displacement, and
  validation reports the paper's argmax beside another decoding;
- out-of-range values: a one-line error before any training, from Python and from the CLI.

Shape legend: b - batch, v - views, t - track frames, s - velocity steps, n - points, k - sampled
points, c - classes.
"""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from amplify_wm.cli import main
from amplify_wm.data import keys
from amplify_wm.models.tokenizer import MotionTokenizer, TokenizerConfig
from amplify_wm.tracks.classes import displacement_classes
from amplify_wm.tracks.grid import grid_points

CENTRE = 15 * 15 // 2


def tiny(**overrides) -> TokenizerConfig:
    kwargs = dict(num_points=100, hidden=32, heads=2, layers=1, dropout=0.0)
    return TokenizerConfig(**{**kwargs, **overrides})


def same_weights(**changes) -> tuple[MotionTokenizer, MotionTokenizer]:
    """The tiny tokenizer (seed 0) and one with ``changes`` that holds the same weights, both in eval mode."""
    torch.manual_seed(0)
    base = MotionTokenizer(tiny()).eval()
    changed = MotionTokenizer(tiny(**changes)).eval()
    changed.load_state_dict(base.state_dict())
    return base, changed


def block_tracks(b: int, moving: int, n: int = 100, horizon: int = 16, seed: int = 0) -> torch.Tensor:
    """(b 1 t n 2) a 10 x 10 grid whose first ``moving`` points slide 2 px per step; the rest stay."""
    g = torch.Generator().manual_seed(seed)
    start = torch.from_numpy(grid_points(int(n**0.5)))[None].repeat(b, 1, 1)  # (b n 2)
    step = torch.zeros(b, n, 2)
    direction = torch.randn(b, 1, 2, generator=g).sign()  # each window moves its points one diagonal way
    step[:, :moving] = direction * (2 * 2 / 128)  # 2 px per step at 128 px
    t = torch.arange(horizon, dtype=torch.float32)[None, :, None, None]
    return (start[:, None] + t * step[:, None]).clamp(-1, 1)[:, None]  # (b 1 t n 2)


def moving_mask(tracks: torch.Tensor) -> torch.Tensor:  # (b n) bool
    return (displacement_classes(tracks, (128, 128), 15) != CENTRE).any(dim=2).any(dim=1)


# ---------------------------------------------------------------------- the loss


def test_focal_loss_equals_the_hand_computation():
    plain, focal = same_weights(focal_gamma=2.0)
    tracks = block_tracks(2, moving=30)
    with torch.no_grad():
        logits = plain.decode_logits(plain.quantize(tracks)[0], tracks[:, :, 0])  # (b v s n c)
        target = displacement_classes(tracks, (128, 128), 15)  # (b v s n)
        ce = F.cross_entropy(logits.flatten(0, -2), target.flatten(), reduction="none")
        p = torch.exp(-ce)
        expected = ((1 - p) ** 2 * ce).mean()
        assert float(focal({keys.TRACKS: tracks})[0]) == pytest.approx(float(expected), rel=1e-5)
        assert float(plain({keys.TRACKS: tracks})[0]) == pytest.approx(float(ce.mean()), rel=1e-5)


@pytest.mark.parametrize("fraction", [0.25, 0.5, 1.0])
def test_the_sampler_draws_moving_points_at_the_stated_rate(fraction):
    torch.manual_seed(0)
    model = MotionTokenizer(tiny(train_points=20, moving_point_fraction=fraction))
    tracks = block_tracks(8, moving=30)
    target = displacement_classes(tracks, (128, 128), 15)
    points = model.sample_points(target)  # (b k)
    assert points.shape == (8, 20)
    assert all(len(set(row.tolist())) == 20 for row in points)  # no point twice
    drawn_moving = moving_mask(tracks).gather(1, points).sum(dim=1)  # (b)
    assert torch.equal(drawn_moving, torch.full((8,), round(fraction * 20)))


def test_the_sampler_takes_every_moving_point_when_a_window_has_too_few():
    torch.manual_seed(0)
    model = MotionTokenizer(tiny(train_points=20, moving_point_fraction=0.5))
    tracks = torch.cat([block_tracks(1, moving=3), block_tracks(1, moving=0), block_tracks(1, moving=90)])
    points = model.sample_points(displacement_classes(tracks, (128, 128), 15))
    drawn_moving = moving_mask(tracks).gather(1, points).sum(dim=1)
    # 3 moving: all three plus 17 static; none moving: 20 static; 90 moving, 10 static: 10 + 10.
    assert drawn_moving.tolist() == [3, 0, 10]
    many = MotionTokenizer(tiny(train_points=20, moving_point_fraction=0.25))
    drawn = (
        moving_mask(block_tracks(1, moving=95))
        .gather(1, many.sample_points(displacement_classes(block_tracks(1, moving=95), (128, 128), 15)))
        .sum()
    )
    assert int(drawn) == 15  # only 5 static points: the other 15 must be moving


def test_uniform_point_sampling_follows_the_data():
    torch.manual_seed(0)
    model = MotionTokenizer(tiny(train_points=20))
    tracks = block_tracks(200, moving=30)
    points = model.sample_points(displacement_classes(tracks, (128, 128), 15))
    share = float(moving_mask(tracks).gather(1, points).float().mean())
    assert abs(share - 0.30) < 0.03  # 4000 draws: the moving share of the window, not more
    assert all(len(set(row.tolist())) == 20 for row in points)


def test_training_loss_is_the_cross_entropy_of_the_points_drawn():
    torch.manual_seed(0)
    sampled = MotionTokenizer(tiny(train_points=20, moving_point_fraction=0.5))
    tracks = block_tracks(4, moving=30)
    target = displacement_classes(tracks, (128, 128), 15)  # (b v s n)
    torch.manual_seed(1)
    points = sampled.sample_points(target)  # the draw the forward pass will make
    sampled.train()
    torch.manual_seed(1)
    loss, _ = sampled({keys.TRACKS: tracks})
    with torch.no_grad():
        logits = sampled.decode_logits(sampled.quantize(tracks)[0], tracks[:, :, 0])  # every point
        picked = logits.gather(3, points[:, None, None, :, None].expand(-1, 1, 15, -1, 225))
        tgt = target.gather(3, points[:, None, None].expand(-1, 1, 15, -1))
        expected = F.cross_entropy(picked.flatten(0, -2), tgt.flatten())
    assert float(loss.detach()) == pytest.approx(float(expected), rel=1e-5)


def test_validation_decodes_every_point_whatever_the_training_sample():
    full, sampled = same_weights(train_points=8, moving_point_fraction=0.5)
    tracks = block_tracks(2, moving=30)
    with torch.no_grad():
        a, ma = full({keys.TRACKS: tracks})
        b, mb = sampled({keys.TRACKS: tracks})
    assert torch.equal(a, b) and ma["moving_delta_auc"] == mb["moving_delta_auc"]


# ---------------------------------------------------------------------- representation


def test_position_embeddings_depend_on_position_alone(tmp_path):
    torch.manual_seed(0)
    model = MotionTokenizer(tiny(point_embedding="position")).eval()
    learned = MotionTokenizer(tiny()).eval()
    tracks = block_tracks(2, moving=30)
    perm = torch.randperm(100)
    with torch.no_grad():
        for m, equivariant in ((model, True), (learned, False)):
            codes = m.quantize(tracks)[0]
            a = m.decode_logits(codes, tracks[:, :, 0])[:, :, :, perm]
            b = m.decode_logits(codes, tracks[:, :, 0, perm])
            assert torch.allclose(a, b, atol=1e-5) == equivariant
    with pytest.raises(ValueError, match="pass start"):
        model.decode_logits(model.quantize(tracks)[0])
    model.save_pretrained(tmp_path / "m")
    loaded = MotionTokenizer.from_pretrained(tmp_path / "m").eval()
    with torch.no_grad():
        assert torch.equal(loaded.reconstruct(tracks), model.reconstruct(tracks))


def test_velocity_and_fsq_scales_rescale_exactly():
    base, scaled = same_weights(velocity_scale=0.5, fsq_scale=3.0)
    tracks = block_tracks(2, moving=30)
    with torch.no_grad():
        base.vel_in.weight.mul_(0.5)  # the same as reading velocities at half scale
        assert torch.allclose(scaled.encode_latent(tracks), 3.0 * base.encode_latent(tracks), atol=1e-6)


def test_decoding_switches_change_only_the_tracks_and_argmax_is_reported_beside():
    base, moving = same_weights(decode="expected_moving")
    tracks = block_tracks(2, moving=30)
    with torch.no_grad():
        codes = base.encode(tracks)
        start = tracks[:, :, 0]
        assert torch.equal(moving.encode(tracks), codes)  # decoding does not touch the codes
        assert torch.equal(moving.decode(codes, start, "argmax"), base.decode(codes, start))
        logits = base.decode_logits(base.indices_to_codes(codes), start)
        step = moving.decode(codes, start).diff(dim=2)  # (b v s n 2)
        stays = logits.argmax(-1) == CENTRE
        assert (step[stays] == 0).all() and not torch.equal(moving.decode(codes, start), base.decode(codes, start))
        _, metrics = moving({keys.TRACKS: tracks})
        _, paper = base({keys.TRACKS: tracks})
    assert metrics["argmax_delta_auc"] == paper["delta_auc"]
    assert metrics["argmax_moving_delta_auc"] == paper["moving_delta_auc"]
    assert "argmax_delta_auc" not in paper


# ---------------------------------------------------------------------- bad values


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"train_points": 0}, "train_points must be in"),
        ({"train_points": 101}, "train_points must be in"),
        ({"moving_point_fraction": 0.5}, "set train_points too"),
        ({"train_points": 20, "moving_point_fraction": 0.0}, "moving_point_fraction must be in"),
        ({"train_points": 20, "moving_point_fraction": 1.5}, "moving_point_fraction must be in"),
        ({"train_points": 4, "moving_point_fraction": 0.1}, "draws no moving point"),
        ({"focal_gamma": -1.0}, "focal_gamma"),
        ({"velocity_scale": 0.0}, "velocity_scale"),
        ({"fsq_scale": -2.0}, "fsq_scale"),
        ({"point_embedding": "positional"}, "point_embedding must be one of"),
        ({"position_frequencies": 0}, "position_frequencies"),
        ({"decode": "mean"}, "decode must be one of"),
        ({"decoder": "regression", "decode": "expected"}, "needs decoder: classification"),
    ],
)
def test_out_of_range_switches_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        tiny(**overrides)


def test_the_cli_refuses_a_bad_switch_in_one_line_before_training(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "train",
            "tokenizer",
            "--config",
            "configs/tokenizer/tiny.yaml",
            "--out_dir",
            str(out),
            "--model.train_points",
            "64",
            "--model.moving_point_fraction",
            "0.001",
        ]
    )
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "draws no moving point" in err[0]
    assert not out.exists()
