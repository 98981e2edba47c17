"""Temporal ensembling, chunk execution, policy bundles and the AMPLIFY policy's inputs."""

from __future__ import annotations

import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))  # the tiny stages helper beside this file

from policy_stages import HashTextEncoder, make_forward, make_inverse, make_stages, make_tokenizer

from amplify_wm.errors import InputError  # noqa: E402
from amplify_wm.pretrained import CheckpointError
from policy.bundle import read_bundle, save_bundle
from policy.ensemble import ChunkExecutor, ExecutionConfig, TemporalEnsembler
from policy.runtime import AmplifyPolicy


# ---------------------------------------------------------------------- ensembling
def test_temporal_ensembler_matches_hand_computed_weights():
    # chunk 3, decay 0.5: weights 1, e^-0.5, e^-1 for the oldest, next, newest prediction of a step.
    ens = TemporalEnsembler(3, decay=0.5)
    w1, w2 = math.exp(-0.5), math.exp(-1.0)
    chunks = [[1.0, 2.0, 3.0], [10.0, 20.0, 30.0], [100.0, 200.0, 300.0], [1000.0, 2000.0, 3000.0]]
    expected = [
        1.0,  # step 0: only chunk 0
        (2.0 + 10.0 * w1) / (1 + w1),  # step 1: chunk 0 (oldest) and chunk 1
        (3.0 + 20.0 * w1 + 100.0 * w2) / (1 + w1 + w2),  # step 2: chunks 0, 1, 2
        (30.0 + 200.0 * w1 + 1000.0 * w2) / (1 + w1 + w2),  # step 3: chunk 0 has run out; chunk 1 is the oldest
    ]
    for chunk, want in zip(chunks, expected):
        x = torch.tensor(chunk, dtype=torch.float64)[None, :, None]  # (1 3 1)
        got = ens.update(x)
        assert got.shape == (1, 1)
        assert got.item() == pytest.approx(want, abs=1e-12)


def test_temporal_ensembler_batched_and_reset_per_environment():
    ens = TemporalEnsembler(2, decay=0.0)  # equal weights: plain means
    a = torch.tensor([[[1.0], [3.0]], [[5.0], [7.0]]])  # (2 2 1)
    b = torch.tensor([[[10.0], [30.0]], [[50.0], [70.0]]])
    assert ens.update(a).flatten().tolist() == [1.0, 5.0]
    ens.reset(torch.tensor([False, True]))  # env 1 starts a new episode
    out = ens.update(b).flatten().tolist()
    assert out[0] == pytest.approx((3.0 + 10.0) / 2)  # env 0 keeps its earlier chunk
    assert out[1] == pytest.approx(50.0)  # env 1 forgot it
    with pytest.raises(ValueError, match="3 environments"):
        ens.update(torch.zeros(3, 2, 1))
    with pytest.raises(ValueError, match="NaN"):
        ens.update(torch.full((2, 2, 1), float("nan")))


def test_chunk_executor_executes_k_then_asks_for_a_new_chunk():
    ex = ChunkExecutor(2, chunk_size=4)
    c0 = torch.arange(8.0).reshape(1, 4, 2).repeat(2, 1, 1)  # (2 4 2)
    assert ex.needs_chunk(2).all()
    assert ex.update(c0)[0].tolist() == [0.0, 1.0]
    assert not ex.needs_chunk(2).any()
    assert ex.update(None)[0].tolist() == [2.0, 3.0]
    assert ex.needs_chunk(2).all()
    c1 = c0 + 100
    assert ex.update(c1)[1].tolist() == [100.0, 101.0]
    ex.reset(torch.tensor([True, False]))
    assert ex.needs_chunk(2).tolist() == [True, False]
    c2 = c0 + 1000
    out = ex.update(c2)
    assert out[0].tolist() == [1000.0, 1001.0]  # restarted on the new chunk
    assert out[1].tolist() == [102.0, 103.0]  # still on its own chunk: the new rows are ignored
    with pytest.raises(ValueError, match="cannot exceed"):
        ChunkExecutor(5, chunk_size=4)


# ---------------------------------------------------------------------- bundles
@pytest.fixture(scope="module")
def stages(tmp_path_factory):
    return make_stages(tmp_path_factory.mktemp("stages"))


def _obs(b: int = 2, cams=("corner",), d: int = 4, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    return {
        "images": {c: rng.integers(0, 255, (b, 128, 128, 3), dtype=np.uint8) for c in cams},
        "proprio": rng.normal(size=(b, d)).astype(np.float32),
        "instruction": ["press the button"] * b,
    }


def test_a_repeated_plan_is_decoded_once_into_the_same_tracks(stages, tmp_path, monkeypatch):
    """The drawn tracks are a function of the plan alone: a plan decoded before comes from the memo,
    equal to decoding it again; rows with the same plan are decoded once; the memo is bounded."""
    from amplify_wm.tracks.grid import grid_points

    out = save_bundle(tmp_path / "bundle", stages["tokenizer"], stages["forward"], stages["inverse"])
    pol = AmplifyPolicy.from_pretrained(out, text_encoder=HashTextEncoder())
    decoded = []
    real = pol.tokenizer.decode
    monkeypatch.setattr(pol.tokenizer, "decode", lambda codes, start: decoded.append(len(codes)) or real(codes, start))
    obs = _obs(b=3)
    obs["images"]["corner"][2] = obs["images"]["corner"][0]  # rows 0 and 2: the same frame, the same plan
    obs["proprio"][2] = obs["proprio"][0]
    codes = pol.plan(obs)
    assert torch.equal(codes[0], codes[2]) and decoded == [len({tuple(c.tolist()) for c in codes})]
    start = torch.from_numpy(grid_points(20))[None, None].expand(3, 1, -1, -1)
    direct = real(codes, start).float().numpy()
    np.testing.assert_array_equal(pol.last_tracks, direct)
    pol.plan(obs)  # the same plans again: nothing decoded, the same tracks
    assert len(decoded) == 1
    np.testing.assert_array_equal(pol.last_tracks, direct)
    monkeypatch.setattr(AmplifyPolicy, "TRACK_CACHE_PLANS", 1)
    pol.plan(_obs(b=2, seed=1))
    assert len(pol._tracks_of_plan) == 1


def test_bundle_round_trip_gives_identical_actions(stages, tmp_path):
    out = save_bundle(tmp_path / "bundle", stages["tokenizer"], stages["forward"], stages["inverse"])
    desc = json.loads((out / "bundle.json").read_text())
    assert desc["kind"] == "amplify" and desc["cameras"] == ["corner"] and desc["frame_stride"] == 4
    assert desc["control_hz"] == 20.0 and desc["sim_hz"] == 80.0 and desc["chunk_size"] == 4
    obs = _obs()
    actions = []
    for _ in range(2):
        pol = AmplifyPolicy.from_pretrained(out, text_encoder=HashTextEncoder())
        pol.reset(2)
        actions.append(torch.stack([pol.select_action(obs) for _ in range(3)]))
    assert actions[0].shape == (3, 2, 4)
    assert torch.equal(actions[0], actions[1])
    assert pol.last_tracks.shape == (2, 1, 16, 400, 2)  # the plan, decoded
    # Only the drawn rows are decoded, the same tracks; the actions do not depend on it.
    full, codes = pol.last_tracks, pol.last_codes
    pol.track_rows = 1
    pol.plan(obs)
    assert torch.equal(pol.last_codes, codes) and np.array_equal(pol.last_tracks, full[:1])
    pol.track_rows = 0
    pol.plan(obs)
    assert pol.last_tracks is None
    pol.track_rows = None
    chunk = pol.predict_action_chunk(obs)
    assert chunk.shape == (2, 4, 4)
    # Chunk execution: the first k actions of the chunk, verbatim.
    pol = AmplifyPolicy.from_pretrained(
        out, text_encoder=HashTextEncoder(), execution=ExecutionConfig(mode="chunk", k=2)
    )
    pol.reset(2)
    first = pol.predict_action_chunk(obs)
    pol.reset(2)
    assert torch.equal(pol.select_action(obs), first[:, 0])
    assert torch.equal(pol.select_action(obs), first[:, 1])


def test_bundle_refuses_stages_that_do_not_belong_together(stages, tmp_path):
    other_tok = make_tokenizer(tmp_path / "other_tok", seed=1)
    fwd_other = make_forward(tmp_path / "fwd_other", other_tok)
    inv_other = make_inverse(tmp_path / "inv_other", other_tok)
    with pytest.raises(CheckpointError, match="forward model was trained on the codes of tokenizer"):
        save_bundle(tmp_path / "b1", stages["tokenizer"], fwd_other, stages["inverse"])
    with pytest.raises(CheckpointError, match="inverse model was trained with tokenizer"):
        save_bundle(tmp_path / "b2", stages["tokenizer"], stages["forward"], inv_other)
    inv_cams = make_inverse(tmp_path / "inv_cams", stages["tokenizer"], views=("corner2",))
    with pytest.raises(CheckpointError, match="cameras"):
        save_bundle(tmp_path / "b3", stages["tokenizer"], stages["forward"], inv_cams)
    inv_size = make_inverse(tmp_path / "inv_size", stages["tokenizer"], image_size=(64, 64))
    with pytest.raises(CheckpointError, match="image_size"):
        save_bundle(tmp_path / "b4", stages["tokenizer"], stages["forward"], inv_size)
    inv_ft = make_inverse(tmp_path / "inv_ft", stages["tokenizer"], forward_fingerprint="0123456789abcdef")
    with pytest.raises(CheckpointError, match="fine-tuned on the plans"):
        save_bundle(tmp_path / "b5", stages["tokenizer"], stages["forward"], inv_ft)
    with pytest.raises(CheckpointError, match="needs a tokenizer and a forward model"):
        save_bundle(tmp_path / "b6", None, None, stages["inverse"])
    with pytest.raises(CheckpointError, match="expected a 'forward' model"):
        save_bundle(tmp_path / "b7", stages["tokenizer"], stages["tokenizer"], stages["inverse"])
    inv_flip = make_inverse(tmp_path / "inv_flip", stages["tokenizer"])  # LIBERO frames turned another way
    meta = json.loads((inv_flip / "config.json").read_text())
    (inv_flip / "config.json").write_text(json.dumps({**meta, "frame_orientation": "flip_vertical"}))
    with pytest.raises(CheckpointError, match="frames turned None, inverse model frames 'flip_vertical'"):
        save_bundle(tmp_path / "b8", stages["tokenizer"], stages["forward"], inv_flip)
    assert not any(p.name.startswith(("b", ".b")) for p in tmp_path.iterdir())  # nothing half-written


def test_bundle_refuses_a_stage_replaced_or_missing_after_assembly(stages, tmp_path):
    out = save_bundle(tmp_path / "bundle", stages["tokenizer"], stages["forward"], stages["inverse"])
    read_bundle(out)
    shutil.rmtree(out / "inverse")
    shutil.copytree(make_inverse(tmp_path / "inv2", stages["tokenizer"], seed=5), out / "inverse")
    with pytest.raises(CheckpointError, match="replaced after the bundle was assembled"):
        AmplifyPolicy.from_pretrained(out, text_encoder=HashTextEncoder())
    shutil.rmtree(out / "forward")
    with pytest.raises(CheckpointError, match=r"missing stage\(s\) \['forward'\]"):
        read_bundle(out)
    with pytest.raises(CheckpointError, match="not a policy bundle"):
        read_bundle(stages["inverse"])


def test_bc_bundle_needs_no_tokenizer_and_refuses_one(stages, tmp_path):
    bc = make_inverse(tmp_path / "bc", None)
    with pytest.raises(CheckpointError, match="behaviour cloning"):
        save_bundle(tmp_path / "bad", stages["tokenizer"], stages["forward"], bc)
    out = save_bundle(tmp_path / "bundle", None, None, bc)
    assert sorted(p.name for p in out.iterdir()) == ["bundle.json", "inverse"]
    pol = AmplifyPolicy.from_pretrained(out)
    pol.reset(3)
    obs = _obs(3)
    del obs["instruction"]  # BC needs no instruction
    assert pol.select_action(obs).shape == (3, 4)
    assert pol.last_tracks is None


def test_policy_refuses_bad_observations(stages, tmp_path):
    out = save_bundle(tmp_path / "bundle", stages["tokenizer"], stages["forward"], stages["inverse"])
    pol = AmplifyPolicy.from_pretrained(out, text_encoder=HashTextEncoder())
    pol.reset(2)
    with pytest.raises(InputError, match=r"no image from camera\(s\) \['corner'\]"):
        pol.select_action(_obs(cams=("corner2",)))
    with pytest.raises(InputError, match=r"proprio'\] must be \(2, 4\)"):
        pol.select_action(_obs(d=7))
    bad = _obs()
    bad["images"]["corner"] = bad["images"]["corner"][:, :64]
    with pytest.raises(InputError, match="must be \\(b, 128, 128, 3\\) uint8"):
        pol.select_action(bad)
    bad = _obs()
    bad["instruction"] = ["x"]
    with pytest.raises(InputError, match="list of 2 strings"):
        pol.select_action(bad)
    with pytest.raises(InputError, match="reset\\(\\) was for 2"):
        pol.select_action(_obs(3))
