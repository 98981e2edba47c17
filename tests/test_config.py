"""Config strictness: YAML presets and dotted overrides are checked key by key, nothing is
ignored silently, and a saved config loads back equal."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest
import yaml

from amplify_wm.cli import MainConfig, main
from amplify_wm.config import (
    ConfigError,
    load_config,
    merge_preset_chain,
    parse_overrides,
    read_preset_chain,
    save_config,
)
from amplify_wm.sim.record import MetaWorldDataConfig
from amplify_wm.tracks.preprocess import CoTrackerConfig, OpenCVConfig, TracksConfig

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _yaml(tmp_path, text: str) -> Path:
    path = tmp_path / "cfg.yaml"
    path.write_text(text)
    return path


# ---------------------------------------------------------------------- unknown keys


def test_unknown_yaml_key_is_named_with_a_hint(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown config key 'episdoes' \(did you mean 'episodes'\?\)"):
        load_config(MetaWorldDataConfig, _yaml(tmp_path, "episdoes: 3\n"))


def test_unknown_nested_yaml_key_names_the_dotted_path(tmp_path):
    with pytest.raises(ConfigError, match=r"'opencv\.methd' \(did you mean 'method'\?\)"):
        load_config(TracksConfig, _yaml(tmp_path, "opencv:\n  methd: lk\n"))
    with pytest.raises(ConfigError, match=r"'tracks\.opencv\.methd' \(did you mean 'method'\?\)"):
        load_config(MainConfig, _yaml(tmp_path, "tracks:\n  opencv:\n    methd: lk\n"))


def test_unknown_override_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"'episdoes' \(did you mean 'episodes'\?\)"):
        load_config(MetaWorldDataConfig, overrides=["--episdoes", "3"])
    with pytest.raises(ConfigError, match=r"'tracks\.opencv\.methd'"):
        load_config(MainConfig, overrides=["--tracks.opencv.methd", "lk"])
    with pytest.raises(ConfigError, match=r"'episdoes'"):  # dict overrides are checked too
        load_config(MetaWorldDataConfig, overrides={"episdoes": 3})


def test_cli_unknown_override_exits_2_naming_it(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["data", "metaworld", "--episdoes", "3", "--out_dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert "episdoes" in err and "episodes" in err
    assert not out.exists()  # rejected before any work


def test_positional_argument_is_rejected():
    with pytest.raises(ConfigError, match="unexpected argument 'three'"):
        parse_overrides(MetaWorldDataConfig, ["three"])


def test_override_without_value_is_rejected():
    with pytest.raises(ConfigError, match="'episodes': missing value"):
        parse_overrides(MetaWorldDataConfig, ["--episodes"])


# ---------------------------------------------------------------------- wrong types


@pytest.mark.parametrize(
    "cls, overrides, yaml_text, pattern",
    [
        (MetaWorldDataConfig, ["--episodes", "three"], None, r"'episodes': expected an integer, got 'three'"),
        (MetaWorldDataConfig, None, "image_size: [128]\n", r"'image_size': expected 2 values"),
        (MetaWorldDataConfig, None, "image_size: 128\n", r"'image_size': expected a list"),
        (MetaWorldDataConfig, None, "keep_failed: 1\n", r"'keep_failed': expected true/false"),
        (MetaWorldDataConfig, None, "tasks: door-open\n", r"'tasks': expected a list"),
        (TracksConfig, ["--grid_size", "2.5"], None, r"'grid_size': expected an integer, got 2\.5"),
        (MainConfig, ["--tracks.grid_size", "2.5"], None, r"'tracks\.grid_size': expected an integer, got 2\.5"),
        (MainConfig, None, "tracks: 3\n", r"'tracks': expected a mapping"),
        (TracksConfig, ["--opencv.fb_threshold", "far"], None, r"'opencv\.fb_threshold': expected a number"),
    ],
)
def test_wrong_type_names_the_key(tmp_path, cls, overrides, yaml_text, pattern):
    path = _yaml(tmp_path, yaml_text) if yaml_text else None
    with pytest.raises(ConfigError, match=pattern):
        load_config(cls, path, overrides)


def test_int_is_accepted_for_a_float_field():
    cfg = load_config(TracksConfig, overrides=["--opencv.fb_threshold", "2"])
    assert cfg.opencv.fb_threshold == 2.0 and isinstance(cfg.opencv.fb_threshold, float)


def test_missing_and_non_mapping_yaml(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        load_config(TracksConfig, tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="must hold a mapping"):
        load_config(TracksConfig, _yaml(tmp_path, "- a\n- b\n"))
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(TracksConfig, _yaml(tmp_path, "a: [1, 2\n"))


# ---------------------------------------------------------------------- __post_init__


@pytest.mark.parametrize(
    "cls, overrides, pattern",
    [
        (MetaWorldDataConfig, ["--episodes", "0"], r"episodes must be >= 1, got 0"),
        (MetaWorldDataConfig, ["--tasks", "[door-open, door-open]"], r"duplicates"),
        (MetaWorldDataConfig, ["--image_size", "[8, 8]"], r"image_size must be at least 16x16"),
        (TracksConfig, ["--tracker", "foo"], r"tracker must be one of .*got 'foo'"),
        (TracksConfig, ["--opencv.method", "farneback"], r"config 'opencv': .*'farneback'"),
        (TracksConfig, ["--source", "video", "--tracker", "sim"], r"sim.*simulator state"),
        (MainConfig, ["--trackers", "[opencv]"], r"must start with the reference 'sim'"),
        (MainConfig, ["--data.episodes", "0"], r"config 'data': episodes must be >= 1"),
    ],
)
def test_post_init_validation_is_a_config_error(cls, overrides, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_config(cls, overrides=overrides)


# ---------------------------------------------------------------------- overrides


def test_dotted_override_sets_only_the_nested_value():
    cfg = load_config(MainConfig, overrides=["--tracks.opencv.method", "lk"])
    assert cfg.tracks.opencv.method == "lk"
    default = MainConfig()
    assert cfg.tracks.opencv.win_size == default.tracks.opencv.win_size
    assert cfg.tracks.out_dir == default.tracks.out_dir  # the rest of the nested default is kept
    assert cfg.data == default.data


def test_dotted_override_inside_a_null_config_section_starts_from_its_defaults():
    from policy.evaluate import EvalPolicyConfig
    from policy.libero_eval import LiberoEvalConfig

    base = ["--simulator", "libero", "--cameras", "null", "--frame_stride", "1", "--policy", "b"]
    cfg = load_config(EvalPolicyConfig, overrides=base + ["--libero.episodes", "5"])  # libero is null by default
    assert cfg.libero == LiberoEvalConfig(episodes=5)
    cfg = load_config(EvalPolicyConfig, overrides=base + ["--execution.mode", "chunk", "--execution.k", "4"])
    assert (cfg.execution.mode, cfg.execution.k) == ("chunk", 4)
    with pytest.raises(ConfigError, match=r"unknown config key 'libero.episdoes'"):
        load_config(EvalPolicyConfig, overrides=base + ["--libero.episdoes", "5"])


def test_override_on_top_of_a_preset(tmp_path):
    path = _yaml(tmp_path, "episodes: 7\ncameras: [corner, corner2]\n")
    cfg = load_config(MetaWorldDataConfig, path, ["--episodes", "2", "--seed=5"])
    assert (cfg.episodes, cfg.cameras, cfg.seed) == (2, ["corner", "corner2"], 5)


def test_list_tuple_and_none_overrides_parse():
    cfg = load_config(MainConfig, overrides=["--data.tasks", "[door-open, hammer]"])
    assert cfg.data.tasks == ["door-open", "hammer"]
    t = load_config(TracksConfig, overrides=["--image_size", "[64, 96]", "--views", "[corner]", "--limit", "null"])
    assert t.image_size == (64, 96) and isinstance(t.image_size, tuple)
    assert t.views == ["corner"] and t.limit is None
    assert load_config(TracksConfig, overrides=["--limit", "3"]).limit == 3


def test_string_fields_take_the_text_verbatim():
    # A str field must not be YAML-parsed: "007" stays "007", "null" stays "null".
    cfg = load_config(TracksConfig, overrides=["--out_dir", "007", "--data", "null"])
    assert cfg.out_dir == "007" and cfg.data == "null"


def test_bare_bool_flag_and_dashes():
    cfg = load_config(MetaWorldDataConfig, overrides=["--keep-failed", "--overwrite", "--episodes", "2"])
    assert cfg.keep_failed is True and cfg.overwrite is True and cfg.episodes == 2
    assert load_config(MainConfig, overrides=["--hide_static"]).hide_static is True
    assert load_config(MetaWorldDataConfig, overrides=["--record_sim", "false"]).record_sim is False
    assert load_config(MetaWorldDataConfig, overrides=["--record_sim=false"]).record_sim is False


def test_bare_flag_on_a_non_bool_field_is_an_error():
    with pytest.raises(ConfigError, match="'episodes': missing value"):
        load_config(MetaWorldDataConfig, overrides=["--episodes"])
    with pytest.raises(ConfigError, match="'episodes'"):
        load_config(MetaWorldDataConfig, overrides=["--episodes", "--overwrite"])


# ---------------------------------------------------------------------- save / load


@pytest.mark.parametrize(
    "cfg",
    [
        MainConfig(
            data=MetaWorldDataConfig(out_dir="x/data", tasks=["hammer"], episodes=2, image_size=(96, 64)),
            trackers=["sim", "opencv", "cotracker"],
            hide_static=True,
            out_dir="x/main",
            branches={"policy": {"experiment": "e.yaml", "overrides": {"eval_overrides": {"seeds": 2}}}},
        ),
        TracksConfig(
            tracker="cotracker",
            views=["corner2"],
            image_size=(64, 96),
            grid_size=8,
            source_horizon=4,
            limit=3,
            opencv=OpenCVConfig(method="lk", fb_threshold=0.5),
            cotracker=CoTrackerConfig(checkpoint="ck/s.pth", device="cuda"),
        ),
        MetaWorldDataConfig(
            out_dir="d",
            tasks=["door-open", "hammer"],
            episodes=3,
            seed=4,
            cameras=["corner2", "corner"],
            image_size=(64, 80),
            frame_stride=2,
            keep_failed=True,
            record_sim=False,
            workers=1,
        ),
    ],
    ids=["main", "tracks", "data"],
)
def test_save_load_round_trip(tmp_path, cfg):
    assert cfg != type(cfg)()  # non-default values, so a loader that ignores the file fails
    path = save_config(cfg, tmp_path / "sub" / "cfg.yaml")
    assert path.is_file()
    assert not list(tmp_path.rglob("*.partial"))
    assert yaml.safe_load(path.read_text())["config_format_version"] == 1
    assert load_config(type(cfg), path) == cfg


# ---------------------------------------------------------------------- presets


# The config class of each folder of presets beside main.yaml, as "module:Class" (imported when asked).
PRESET_CLASSES = {
    "forward": "amplify_wm.commands.forward:TrainForwardConfig",
    "regressor": "amplify_wm.commands.forward:TrainRegressorConfig",
    "tokenizer": "amplify_wm.commands.tokenizer:TrainTokenizerConfig",
    "inverse": "policy.train:TrainInverseConfig",
    "video": "video_diffusion.train:TrainVideoConfig",
    "eval": "policy.evaluate:EvalPolicyConfig",
    "experiments": "policy.experiments.config:ExperimentConfig",
}


def _preset_class(path: Path):
    rel = path.relative_to(CONFIGS)
    if rel == Path("main.yaml"):
        return MainConfig
    if rel.parts[0] == "data":
        return MetaWorldDataConfig
    if rel.parts[0] == "tracks":
        return TracksConfig
    if rel.parts[0] not in PRESET_CLASSES:
        raise AssertionError(f"preset {rel} has no known config class; add it to this test")
    module, name = PRESET_CLASSES[rel.parts[0]].split(":")
    return getattr(importlib.import_module(module), name)


PRESETS = sorted(p for p in CONFIGS.glob("**/*.yaml") if p.parent.name != "common")  # common/: partial bases


def test_presets_exist():
    assert {p.relative_to(CONFIGS).as_posix() for p in PRESETS} >= {
        "main.yaml",
        "data/metaworld.yaml",
        "tracks/sim.yaml",
        "tracks/opencv.yaml",
        "tracks/cotracker.yaml",
        "tokenizer/tiny.yaml",
        "tokenizer/paper.yaml",
        "forward/tiny.yaml",
        "forward/paper.yaml",
        "regressor/tiny.yaml",
        "regressor/paper.yaml",
    }


@pytest.mark.parametrize("path", PRESETS, ids=[p.relative_to(CONFIGS).as_posix() for p in PRESETS])
def test_every_preset_loads_into_its_class(path):
    cls = _preset_class(path)
    cfg = load_config(cls, path)
    assert type(cfg) is cls
    # Every value the preset (after its bases) sets is the value the config holds.
    _holds(cfg, merge_preset_chain(read_preset_chain(path))[0], path.name)


def _holds(got, value, where: str) -> None:
    """``got`` (a config value) holds what the preset set: a mapping's keys and a list's items, recursively."""
    if isinstance(value, dict):
        for k, v in value.items():
            _holds(got[k] if isinstance(got, dict) else getattr(got, k), v, f"{where}.{k}")
    elif isinstance(value, list):
        assert len(got) == len(value), where
        for i, (g, v) in enumerate(zip(got, value)):
            _holds(g, v, f"{where}[{i}]")
    else:
        assert got == value, where


# ---------------------------------------------------------------------- free mappings
def test_a_free_mapping_field_is_replaced_whole_and_takes_new_keys(tmp_path):
    """`dict[str, Any]` fields (the main job's branches, a stage's overrides) are not config
    classes: YAML replaces them as a whole, dotted overrides may add keys inside them; a typo in a
    config class next to them is still an error."""
    cfg = load_config(
        MainConfig,
        _yaml(
            tmp_path,
            "branches:\n  policy: {experiment: e.yaml}\ntokenizer:\n  config: t.yaml\n  overrides: {train.steps: 3}\n",
        ),
    )
    assert cfg.branches == {"policy": {"experiment": "e.yaml"}}  # "video" (a default) is gone: replaced whole
    assert cfg.tokenizer.config == "t.yaml" and cfg.tokenizer.overrides == {"train.steps": 3}
    cfg = load_config(MainConfig, overrides=["--branches.video.eval.seeds", "2", "--tokenizer.overrides.lr", "0.1"])
    assert cfg.branches["video"] == {"eval": {"seeds": 2}} and cfg.branches["policy"] == {}
    assert cfg.tokenizer.overrides == {"lr": 0.1}
    with pytest.raises(ConfigError, match="tokenizer.confg"):
        load_config(MainConfig, overrides=["--tokenizer.confg", "x.yaml"])


def test_help_and_unknown_command_list_every_command_including_the_branches(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for words in ("run", "train tokenizer", "train inverse", "eval policy", "train video", "generate"):
        assert words in out, words
    assert main(["trian", "tokenizer"]) == 2
    err = capsys.readouterr().err
    assert "unknown command 'trian tokenizer'" in err and "experiment policy" in err


def test_a_preset_section_over_a_null_default_keeps_the_sections_defaults(tmp_path):
    """`eval policy --config configs/eval/libero.yaml --libero.episodes 2`: the preset's `libero`
    section lists only some keys over a null default; the others keep their declared defaults, can
    be overridden, and defaults resolved from other fields follow the user's values (episodes per
    task from the suite), not the defaults' suite."""
    from policy.evaluate import EvalPolicyConfig

    cfg = load_config(EvalPolicyConfig, "configs/eval/libero.yaml", ["--policy", "x", "--libero.episodes", "2"])
    assert cfg.libero.episodes == 2 and cfg.libero.cameras == ["agentview", "eye_in_hand"]
    assert load_config(EvalPolicyConfig, "configs/eval/libero.yaml", ["--policy", "x"]).libero.episodes == 10
    ninety = load_config(EvalPolicyConfig, "configs/eval/libero.yaml", ["--policy", "x", "--libero.suite", "libero_90"])
    assert ninety.libero.episodes == 1  # the paper's one init state per LIBERO-90 task
    preset = tmp_path / "p.yaml"
    preset.write_text("simulator: libero\ncameras: null\nframe_stride: 1\nlibero:\n  suite: libero_90\n")
    assert load_config(EvalPolicyConfig, preset, ["--policy", "x"]).libero.episodes == 1
    bare = [
        "--policy",
        "x",
        "--simulator",
        "libero",
        "--cameras",
        "null",
        "--frame_stride",
        "1",
        "--libero.suite",
        "libero_90",
    ]
    assert load_config(EvalPolicyConfig, None, bare).libero.episodes == 1  # no preset: the section from its defaults
    with pytest.raises(ConfigError, match="libero.episdoes"):
        load_config(EvalPolicyConfig, "configs/eval/libero.yaml", ["--policy", "x", "--libero.episdoes", "2"])
