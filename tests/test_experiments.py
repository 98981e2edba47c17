"""The experiments dataset's split and per-camera samples, and the image encoders that learn."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from amplify_wm.config import load_config
from amplify_wm.data import keys
from amplify_wm.data.dataset import DataConfig, WindowDataset, split_episodes
from amplify_wm.data.reader import EpisodeRef
from amplify_wm.models.encoders import random_shift
from amplify_wm.models.forward import TEXT_EMB, ConditioningConfig, ForwardConfig, ForwardModel
from amplify_wm.sim.metaworld_env import AVDC_TASKS
from amplify_wm.sim.record import MetaWorldDataConfig
from amplify_wm.training.trainer import TrainConfig, param_groups


def test_the_experiments_dataset_config_is_avdcs_protocol():
    cfg = load_config(MetaWorldDataConfig, "configs/data/metaworld_experiments.yaml", [])
    assert cfg.tasks == list(AVDC_TASKS) and len(cfg.tasks) == 11
    assert cfg.cameras == ["corner", "corner2", "corner3"] and cfg.episodes >= 25
    # Its seeds (base 1) are disjoint from the main job's (base 0) and the evaluation bases (>= 9).
    seeds = {cfg.seed * 100000 + j * 1000 + k for j in range(11) for k in range(cfg.episodes * cfg.max_attempts)}
    other = {b * 100000 + j * 1000 + k for b in (0, 9, 10) for j in range(11) for k in range(1000)}
    assert not seeds & other


@pytest.mark.parametrize("val_fraction", [0.2, 0.5])
def test_the_split_holds_no_episode_in_both_train_and_validation(val_fraction):
    refs = [EpisodeRef("metaworld", task, i, f"{task}.hdf5") for task in AVDC_TASKS for i in range(25)]
    train = split_episodes(refs, "train", val_fraction)
    val = split_episodes(refs, "val", val_fraction)
    assert not set(train) & set(val) and len(train) + len(val) == len(refs)
    for task in AVDC_TASKS:  # every task is held out in part, always its last episodes
        held = sorted(r.index for r in val if r.task == task)
        assert held == list(range(25 - len(held), 25)) and len(held) >= 1


def test_each_camera_of_an_episode_is_its_own_single_view_sample(mw_data, mw_tracks):
    both = DataConfig(data=str(mw_data), tracks=str(mw_tracks), views=["corner", "corner2"], val_fraction=0.0)
    apart = DataConfig(**{**both.__dict__, "view_samples": True})
    joint = WindowDataset(both, "all", fields=(keys.TRACKS, keys.IMAGES))
    single = WindowDataset(apart, "all", fields=(keys.TRACKS, keys.IMAGES))
    assert apart.sample_views == 1 and both.sample_views == 2
    assert len(single) == 2 * len(joint)
    for i in (0, len(single) - 1):
        item = single[i]
        assert item[keys.TRACKS].shape[0] == 1 and item[keys.IMAGES].shape[0] == 1
        episode, slot, t = (int(x) for x in single.index[i])
        j = int(np.flatnonzero((joint.index[:, 0] == episode) & (joint.index[:, 2] == t))[0])
        torch.testing.assert_close(item[keys.TRACKS][0], joint[j][keys.TRACKS][slot])  # camera `slot`'s own view
        assert torch.equal(item[keys.IMAGES][0], joint[j][keys.IMAGES][slot])
    # Models built for one view accept the samples; a two-view model does not.
    from amplify_wm.data.inputs import check_data_fits
    from amplify_wm.pretrained import CheckpointError

    check_data_fits(apart, ConditioningConfig(num_views=1), "test")
    with pytest.raises(CheckpointError, match="per sample"):
        check_data_fits(apart, ConditioningConfig(num_views=2), "test")


def _model(cond: ConditioningConfig, **kw) -> ForwardModel:
    """A one-layer, 32-wide forward model on the image encoder ``cond``."""
    return ForwardModel(ForwardConfig(cond=cond, hidden=32, layers=1, heads=2, code_dim=32, **kw))


def _cnn_model(**cond) -> ForwardModel:
    torch.manual_seed(0)
    c = ConditioningConfig(vision_weights="none", vision_frozen=False, vision_arch="cnn", vision_width=32, **cond)
    return _model(c, dropout=0.0)


def _batch(b: int = 2) -> dict:
    g = torch.Generator().manual_seed(0)
    return {
        keys.IMAGES: torch.randint(0, 256, (b, 1, 128, 128, 3), dtype=torch.uint8, generator=g),
        TEXT_EMB: torch.randn(b, 384, generator=g),
        "codes": torch.randint(0, 1920, (b, 15), generator=g),
    }


def test_a_trained_encoder_learns_and_a_frozen_one_does_not():
    for model, trained in (
        (_cnn_model(), True),
        (_model(ConditioningConfig(vision_weights="none", vision_input_size=64)), False),
    ):
        model.train()
        before = {k: v.clone() for k, v in model.cond.vision.state_dict().items()}
        opt = torch.optim.AdamW(param_groups(model, TrainConfig(lr=1e-2)), lr=1e-2)
        loss, _ = model(_batch())
        loss.backward()
        opt.step()
        after = model.cond.vision.state_dict()
        moved = any(not torch.equal(before[k], after[k]) for k in before)
        assert moved == trained, f"{type(model.cond.vision).__name__}: weights moved={moved}"


def test_random_shift_moves_the_frame_and_is_off_at_evaluation():
    img = torch.zeros(1, 1, 16, 16, 3, dtype=torch.uint8)
    img[0, 0, 8, 8] = 255
    torch.manual_seed(3)
    shifted = random_shift(img, pad=4)
    r, c = (int(x) for x in torch.nonzero(shifted[0, 0, :, :, 0])[0])
    assert abs(r - 8) <= 4 and abs(c - 8) <= 4 and (r, c) != (8, 8)
    assert random_shift(img, pad=0) is img
    model = _cnn_model(augment_shift=4)
    batch = _batch()
    model.eval()
    with torch.no_grad():
        plain = model.cond(batch)
        assert torch.equal(model.cond(batch), plain), "evaluation must not augment"
        model.train()
        assert not torch.equal(model.cond(batch), plain), "training augments"
    with pytest.raises(ValueError, match="trained encoder"):
        ConditioningConfig(vision_weights="none", augment_shift=4)  # a frozen encoder's tokens are cached


def test_the_encoder_learning_rate_scale_makes_its_own_groups():
    model = _model(
        ConditioningConfig(vision_weights="none", vision_frozen=False, vision_lr_scale=0.1, vision_input_size=64)
    )
    groups = param_groups(model, TrainConfig(lr=1e-3, weight_decay=0.01))
    vision = {id(p) for p in model.cond.vision.parameters()}
    for g in groups:
        ids = {id(p) for p in g["params"]}
        assert ids <= vision or not ids & vision  # a group is all encoder or none of it
        assert g["lr"] == pytest.approx(1e-4 if ids <= vision else 1e-3)
    assert sum(len(g["params"]) for g in groups) == sum(1 for p in model.parameters() if p.requires_grad)
    with pytest.raises(ValueError, match="compact CNN"):
        ConditioningConfig(vision_arch="cnn")  # no pretrained weights exist for it


@pytest.mark.parametrize(
    "override, named", [(["--cameras", "[corner, cornr]"], "cornr"), (["--tasks", "[door-open, hamer]"], "hamer")]
)
def test_the_experiments_config_with_an_unknown_camera_or_task_stops_before_any_work(tmp_path, capsys, override, named):
    from amplify_wm.cli import main

    out = tmp_path / "data"
    preset = "configs/data/metaworld_experiments.yaml"
    argv = ["data", "metaworld", "--config", preset, *override, "--out_dir", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert named in err and err.strip().count("\n") == 0  # one line naming it
    assert not out.exists() or not any(out.iterdir())
