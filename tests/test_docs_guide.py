"""docs/GUIDE.md's command sequences run as written, at tiny size.

Each ```bash block after a ``<!-- guide-run: NAME -->`` marker is read from the guide itself, and
every `amplify-wm ...` line of it is run through ``amplify_wm.cli.main`` in a scratch folder laid
out as the guide assumes (``configs/`` linked to the repository's, the user's own files under
``data/``), with the guide's arguments first and a few tiny-size overrides after them (2 training
steps, one task, one rollout): so a command, a field or a path the guide names that does not exist,
or two steps that do not fit together, fails here. The block marked ``guide-check: many_gpus`` needs
several processes: its launcher lines are checked against the two-process launch that
tests/test_multiprocess.py runs for every `train` command.

The sequences build on each other as the guide's sections do: the world model of section 2 serves
the policy of section 3 and the videos of section 5.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shlex
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from PIL import Image
from tiny_model import QUIET

ROOT = Path(__file__).parent.parent
GUIDE = ROOT / "docs" / "GUIDE.md"

# Appended after the guide's own arguments (the last value of a key wins): tiny sizes only, nothing
# that changes what a command does.
EVAL_QUIET = ["--num_workers", "0", "--video", "false", "--progress", "false"]  # an evaluation's own workers and bars
STEPS = [
    "--train.steps",
    "2",
    "--train.batch_size",
    "4",
    "--train.eval_every",
    "2",
    "--train.save_every",
    "2",
    "--train.eval_batches",
    "1",
    *QUIET,
]
TINY = {
    ("data", "metaworld"): ["--tasks", "[button-press]", "--episodes", "2", "--workers", "1"],
    ("tracks",): ["--workers", "1"],
    ("train",): STEPS,
    ("eval", "tokenizer"): ["--gif", "false", "--max_batches", "1"],
    ("eval", "forward"): ["--gif", "false", "--max_batches", "1"],
    ("eval", "video"): ["--max_clips", "2", "--steps", "2", "--gif", "false"],
    ("generate",): ["--steps", "2"],
}
EVAL_METAWORLD = [
    "--tasks",
    "[button-press]",
    "--seeds",
    "1",
    "--max_env_steps",
    "12",
    *EVAL_QUIET,
]
EVAL_LIBERO = [
    "--libero.tasks",
    "[0]",
    "--libero.episodes",
    "1",
    "--libero.max_env_steps",
    "4",
    *EVAL_QUIET,
]


def guide_blocks(kind: str = "run") -> dict[str, list[list[str]]]:
    """``{name: [argv after the launcher word, ...]}`` of every block marked ``guide-<kind>: name``."""
    text = GUIDE.read_text()
    out = {}
    for name, block in re.findall(rf"<!-- guide-{kind}: (\w+) -->\n```bash\n(.*?)```", text, flags=re.DOTALL):
        lines = [shlex.split(line, comments=True) for line in block.replace("\\\n", " ").splitlines()]
        out[name] = [t for t in lines if t]
    return out


def tiny(argv: list[str]) -> list[str]:
    """The tiny-size overrides for one `amplify-wm` command line."""
    words = tuple(argv[: next(i for i, t in enumerate(argv) if t.startswith("--"))])
    extra = [o for key, o in TINY.items() if words[: len(key)] == key]
    if words == ("train", "inverse") and "--finetune_steps" not in argv:  # BC sets 0: keep it
        extra.append(["--finetune_steps", "1"])
    if words == ("eval", "policy"):
        extra.append(EVAL_LIBERO if "configs/eval/libero.yaml" in argv else EVAL_METAWORLD)
    return [t for o in extra for t in o]


def run_block(name: str, capsys=None) -> list[list[str]]:
    """Run every line of the guide's block ``name`` in the current folder; return what ran."""
    from amplify_wm.cli import main

    ran = []
    for line in guide_blocks()[name]:
        assert line[0] == "amplify-wm", f"guide block {name}: only amplify-wm lines run here, got {line}"
        argv = line[1:]
        code = main([*argv, *tiny(argv)])
        err = capsys.readouterr().err[-3000:] if capsys is not None else "(stderr above)"
        assert code == 0, f"guide block {name}: amplify-wm {shlex.join(argv)} -> exit {code}\n{err}"
        ran.append(argv)
    return ran


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """A scratch folder laid out as the guide assumes, made the working directory for the module."""
    root = tmp_path_factory.mktemp("guide")
    (root / "configs").symlink_to(ROOT / "configs")
    old = os.getcwd()
    os.chdir(root)
    yield root
    os.chdir(old)


def _frames(mw_data: Path, task: str, camera: str = "corner") -> np.ndarray:
    with h5py.File(mw_data / f"{task}.hdf5", "r") as f:
        return f[f"data/demo_0/obs/{camera}_rgb"][:]  # (t H W 3) uint8, upright


# ---------------------------------------------------------------------- 1. own videos
def test_own_videos_to_tracks_and_a_world_model(workspace, mw_data, capsys):
    from amplify_wm.tracks.viz import write_video

    # The user's folder: two tasks, two clips each (one is held out), an instruction sidecar for one.
    for task, source in (("open_the_drawer", "door-open"), ("press_the_button", "button-press")):
        frames = _frames(mw_data, source)
        folder = workspace / "data" / "my_videos" / task
        folder.mkdir(parents=True)
        for k in range(2):
            write_video(frames[k : k + 24], folder / f"clip_{k:03d}.gif")
    (workspace / "data" / "my_videos" / "open_the_drawer" / "clip_000.txt").write_text("open the top drawer\n")
    Image.fromarray(_frames(mw_data, "door-open")[0]).save(workspace / "frame.png")

    ran = run_block("videos", capsys)
    assert [a[:2] for a in ran] == [
        ["tracks", "--source"],
        ["viz", "tracks"],
        ["train", "tokenizer"],
        ["train", "forward"],
        ["predict-tracks", "--checkpoint"],
    ]
    assert len(list((workspace / "data" / "tracks" / "my_videos").rglob("demo_*.hdf5"))) == 4
    assert (workspace / "drawer.gif").is_file() and (workspace / "plan.png").is_file()
    assert (workspace / "runs" / "forward" / "my_videos" / "model" / "model.safetensors").is_file()


# ---------------------------------------------------------------------- 2. the world model
@pytest.fixture(scope="module")
def world_model(workspace):
    return run_block("world_model")


def test_world_model_sequence(world_model, workspace):
    assert [a[:2] for a in world_model][:2] == [["data", "metaworld"], ["tracks", "--config"]]
    for run in ("tokenizer/mw", "forward/mw", "regressor/mw"):
        assert (workspace / "runs" / run / "model" / "config.json").is_file(), run
    scores = json.loads((workspace / "runs" / "forward" / "mw" / "eval_forward_val.json").read_text())
    assert scores["episodes"] == 1  # the held-out demo of 2 (val_fraction 0.2, at least one)
    for name in ("amplify", "zero_motion", "regression"):  # the plans beside zero motion and the baseline
        assert 0 <= scores[name]["delta_auc"] <= 1, name
    assert "paired_moving" not in scores  # one held-out episode: nothing to pair over


def test_eval_forward_pairs_the_plans_with_each_baseline_by_episode(world_model, workspace):
    from amplify_wm.cli import main

    out = workspace / "eval_forward_all.json"
    argv = ["eval", "forward", "--checkpoint", "runs/forward/mw", "--baseline", "runs/regressor/mw"]
    assert main([*argv, "--split", "all", "--gif", "false", "--out", str(out)]) == 0
    scores = json.loads(out.read_text())
    eps = scores["per_episode"]
    assert scores["episodes"] == 2 and len(eps) == 2 and {e["task"] for e in eps} == set(scores["per_task"])
    assert all("/demo_" in e["name"] for e in eps)  # which episode, by its name in the data
    total = sum(e["moving_steps"] for e in eps)
    for name in ("amplify", "regression"):  # the episodes' weighted means are the split's
        split = scores["moving_points"][name]["delta_auc"]
        assert sum(e[name]["delta_auc"] * e["moving_steps"] for e in eps) / total == pytest.approx(split)
    paired = scores["paired_moving"]["amplify_minus_regression"]
    moving = scores["moving_points"]
    assert paired["difference"] == pytest.approx(moving["amplify"]["delta_auc"] - moving["regression"]["delta_auc"])
    assert paired["units"] == 2 and paired["interval"][0] <= paired["difference"] <= paired["interval"][1]
    assert set(scores["paired_moving"]) == {"amplify_minus_zero_motion", "amplify_minus_regression"}


# ---------------------------------------------------------------------- 3. policy on Meta-World
def test_policy_on_metaworld(world_model, workspace, capsys):
    run_block("policy_metaworld", capsys)
    for policy in ("mw", "mw_bc", "expert"):
        results = json.loads((workspace / "runs" / "eval_policy" / policy / "results.json").read_text())
        assert results["episodes"] == 1, policy
    assert json.loads((workspace / "runs" / "policy" / "mw" / "bundle.json").read_text())


# ---------------------------------------------------------------------- 4. own LIBERO-format data
def _write_libero_file(path: Path, frames: np.ndarray, instruction: str, demos: int = 2) -> None:
    """A `<task>_demo.hdf5` in LIBERO's layout: frames stored upside down, joints + gripper, 7-d actions."""
    rng = np.random.default_rng(0)
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["problem_info"] = json.dumps({"language_instruction": instruction})
        for d in range(demos):
            t = len(frames) - demos
            clip = frames[d : d + t, ::-1]  # LIBERO renders upside down
            obs = data.create_group(f"demo_{d}/obs")
            obs["agentview_rgb"] = clip
            obs["eye_in_hand_rgb"] = clip[:, :, ::-1]
            obs["joint_states"] = rng.normal(size=(t, 7)).astype(np.float32)
            obs["gripper_states"] = rng.uniform(0, 0.04, size=(t, 2)).astype(np.float32)
            data[f"demo_{d}/actions"] = np.tanh(rng.normal(size=(t, 7))).astype(np.float32)


def test_policy_on_own_libero_format_data(workspace, mw_data, capsys, monkeypatch):
    real_libero = importlib.util.find_spec("libero") is not None  # the `libero` extra, which CI installs
    if not real_libero:  # LIBERO's simulator alone is stood in for (tests/test_rollouts.py); the rest is real
        sys.path.insert(0, str(ROOT / "tests"))
        from test_rollouts import _fake_libero

        _fake_libero(monkeypatch, workspace / "fake_libero")
        suites = sys.modules["libero.libero"].benchmark.get_benchmark_dict()
        monkeypatch.setattr(
            sys.modules["libero.libero"].benchmark,
            "get_benchmark_dict",
            lambda: {**suites, "libero_object": suites["libero_10"]},
        )
    folder = workspace / "data" / "my_libero"
    folder.mkdir(parents=True)
    for task, source in (
        ("pick_up_the_alphabet_soup_and_place_it_in_the_basket", "button-press"),
        ("pick_up_the_cream_cheese_and_place_it_in_the_basket", "door-open"),
    ):
        _write_libero_file(folder / f"{task}_demo.hdf5", _frames(mw_data, source), task.replace("_", " "))

    ran = run_block("policy_libero", capsys)
    assert ["bundle", "policy"] == ran[4][:2] and ran[4][-4:] == ["--frame_stride", "1", "--sim_hz", "20"]
    bundle = json.loads((workspace / "runs" / "policy" / "my_libero" / "bundle.json").read_text())
    assert sorted(bundle["cameras"]) == ["agentview", "eye_in_hand"]
    out = json.loads((workspace / "runs" / "eval_policy" / "my_libero" / "results.json").read_text())
    assert out["episodes"] == 1 and len(out["tasks"]) == 1 and next(iter(out["tasks"])).startswith("libero_object/")


def test_policy_on_a_lerobot_dataset(workspace, capsys, lerobot_format, libero_installed):
    """Section 4's LIBERO-format files exported to a LeRobot dataset, every stage trained on that,
    the policy evaluated in LIBERO."""
    ran = run_block("policy_lerobot", capsys)
    assert ran[0][:2] == ["export", "lerobot"]
    info = json.loads((workspace / "data" / "lerobot" / "my_libero" / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_episodes"] == 4
    assert len(list((workspace / "data" / "tracks" / "my_lerobot").rglob("demo_*.hdf5"))) == 4
    out = json.loads((workspace / "runs" / "eval_policy" / "my_lerobot" / "results.json").read_text())
    assert out["episodes"] == 1 and next(iter(out["tasks"])).startswith("libero_object/")


# ---------------------------------------------------------------------- 5. videos
def test_generate_and_score_videos(world_model, workspace, mw_data, capsys):
    Image.fromarray(_frames(mw_data, "button-press")[0]).save(workspace / "first.png")
    run_block("video", capsys)
    assert (workspace / "clip.gif").is_file()
    scores = json.loads((workspace / "runs" / "video" / "mw" / "eval_video_val.json").read_text())
    for name in ("copy_first_frame", "text_only", "predicted_tokens", "true_tokens"):
        assert scores[name]["psnr"] > 0, name
    assert "predicted_tokens_minus_text_only" in scores  # the motion model against its text-only baseline


# ---------------------------------------------------------------------- 6. many GPUs
def test_many_gpu_launches_are_the_ones_the_multiprocess_tests_run():
    """The launches need several processes, so they are not run here: each line's command part is
    an existing `train` command and preset, and the two-CPU-process line carries exactly the flags of
    tests/test_multiprocess.py's `accelerate_launch` (which runs it for every `train` command)."""
    sys.path.insert(0, str(ROOT / "tests"))
    import test_multiprocess

    from amplify_wm.cli import main

    (lines,) = guide_blocks("check").values()
    launchers = {t[t.index("accelerate") if "accelerate" in t else t.index("torchrun")] for t in lines}
    assert launchers == {"accelerate", "torchrun"}
    reference = test_multiprocess.accelerate_launch("train")
    reference = reference[1 : reference.index("--main_process_port")]  # launch ... --dynamo_backend no
    two_cpu = [t for t in lines if "--num_processes" in t and t[t.index("--num_processes") + 1] == "2"]
    assert len(two_cpu) == 1 and two_cpu[0][0] == "OMP_NUM_THREADS=1"
    assert two_cpu[0][2 : 2 + len(reference)] == reference
    for t in lines:
        argv = t[t.index("amplify_wm.cli") + 1 :]
        assert argv[0] == "train" and Path(ROOT / argv[argv.index("--config") + 1]).is_file(), t
        assert main([*argv[:2], "--help"]) == 0
