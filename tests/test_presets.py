"""Presets that inherit (``base:``): every preset under configs/ resolves for its command, a
preset says only what differs from its base, bad bases are clear errors, and ``config show``
names the level that set each key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from amplify_wm.cli import _commands, main, preset_command
from amplify_wm.commands.forward import TrainForwardConfig
from amplify_wm.config import (
    ConfigError,
    load_config,
    load_config_with_sources,
    read_preset_chain,
    show_config,
    to_dict,
)
from amplify_wm.sim.record import MetaWorldDataConfig
from amplify_wm.tracks.preprocess import TracksConfig
from amplify_wm.training.runs import dotted

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = _commands()[0]
# Each preset folder's command: what `config show` infers must be what the folder says.
FOLDER_COMMAND = {
    "data": ("data", "metaworld"),
    "tracks": ("tracks",),
    "tokenizer": ("train", "tokenizer"),
    "forward": ("train", "forward"),
    "regressor": ("train", "regressor"),
    "inverse": ("train", "inverse"),
    "video": ("train", "video"),
    "eval": ("eval", "policy"),
    "experiments": ("experiment", "policy"),
}
PRESETS = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "configs").glob("**/*.yaml"))
COMMON = [p for p in PRESETS if p.startswith("configs/common/")]  # partial presets: bases only


@pytest.fixture(autouse=True)
def _at_root(monkeypatch):
    monkeypatch.chdir(ROOT)  # presets name each other relative to the repository root


def _expected_command(path: str) -> tuple[str, ...]:
    rel = Path(path).relative_to("configs")
    return ("run",) if rel == Path("main.yaml") else FOLDER_COMMAND[rel.parts[0]]


@pytest.mark.parametrize("path", [p for p in PRESETS if p not in COMMON])
def test_every_preset_resolves_for_its_command(path, tmp_path):
    words = preset_command(path, commands=COMMANDS)
    assert words == _expected_command(path)
    cfg = load_config(COMMANDS[words], path)  # what `amplify-wm <words> --config <path>` loads
    shown = _write(tmp_path, "shown.yaml", show_config(COMMANDS[words], path))
    assert load_config(COMMANDS[words], shown) == cfg  # `config show` prints this very config
    if words == ("experiment", "policy"):  # and every preset the experiment loads, with its overrides
        for fwd in cfg.forwards:
            if fwd.config:
                load_config(
                    COMMANDS[("train", "forward")],
                    fwd.config,
                    {**dotted(cfg.forward_overrides or {}), **dotted(fwd.overrides)},
                )
        for run in cfg.runs:
            load_config(
                COMMANDS[("train", "inverse")],
                run.inverse,
                {**dotted(cfg.inverse_overrides or {}), **dotted(run.overrides)},
            )
        load_config(COMMANDS[("eval", "policy")], cfg.eval, {**dotted(cfg.eval_overrides or {}), "policy": "x"})
    if words == ("run",):
        for stage in ("tokenizer", "forward", "regressor"):
            section = getattr(cfg, stage)
            load_config(COMMANDS[("train", stage)], section.config, dotted(section.overrides))


def test_every_common_preset_is_a_base_and_no_preset_tells_history():
    named = set()
    for path in PRESETS:
        named.update(f for f, _ in read_preset_chain(path)[:-1])
        assert "issue " not in (ROOT / path).read_text().lower(), path
    assert set(COMMON) <= named, set(COMMON) - named


# ---------------------------------------------------------------------- inheritance


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_a_chain_of_bases_merges_mappings_key_by_key_and_replaces_lists_and_scalars(tmp_path):
    _write(
        tmp_path,
        "shared/root.yaml",
        "data: {data: d0, views: [a, b], view_samples: true}\n"
        "train: {steps: 10, lr: 0.5, betas: [0.1, 0.2]}\nout_dir: o0\n",
    )
    _write(tmp_path, "mid.yaml", "base: shared/root.yaml\ntrain: {steps: 20}\ndata: {views: [c]}\n")
    child = _write(tmp_path, "stage/child.yaml", "base: ../mid.yaml\ntrain: {lr: 0.25}\nout_dir: o2\n")
    cfg, sources = load_config_with_sources(TrainForwardConfig, child, ["--train.seed", "3"])
    assert (cfg.data.data, cfg.data.views, cfg.data.view_samples) == ("d0", ["c"], True)  # list replaced whole
    assert (cfg.train.steps, cfg.train.lr, cfg.train.betas, cfg.train.seed) == (20, 0.25, (0.1, 0.2), 3)
    assert cfg.out_dir == "o2" and cfg.model == TrainForwardConfig().model  # unset: the defaults
    root, mid = str(tmp_path / "shared/root.yaml"), str(tmp_path / "mid.yaml")
    assert sources[("data", "data")] == root and sources[("data", "views")] == mid
    assert sources[("train", "lr")] == str(child) and sources[("train", "seed")] == "override"
    # A base is relative to the file that names it, not to the working directory.
    assert [Path(f).name for f, _ in read_preset_chain(child)] == ["root.yaml", "mid.yaml", "child.yaml"]


def test_a_free_mapping_merges_key_by_key_across_bases(tmp_path):
    from policy.experiments import ExperimentConfig

    base = _write(tmp_path, "a.yaml", "eval_overrides: {libero: {suite: libero_object, episodes: 2}, num_workers: 1}\n")
    child = _write(tmp_path, "b.yaml", f"base: {base.name}\neval_overrides: {{libero: {{episodes: 10}}}}\n")
    cfg = load_config(ExperimentConfig, child)
    assert cfg.eval_overrides == {"libero": {"suite": "libero_object", "episodes": 10}, "num_workers": 1}


def test_the_10_init_state_preset_differs_from_its_base_only_in_episodes():
    from policy.experiments import ExperimentConfig

    two = to_dict(load_config(ExperimentConfig, "configs/experiments/libero_object_zero_shot_cpu.yaml"))
    ten = to_dict(load_config(ExperimentConfig, "configs/experiments/libero_object_zero_shot_10_cpu.yaml"))
    diff = {k for k in two if two[k] != ten[k]}
    assert diff == {"name", "description", "eval_overrides", "out_dir"}
    assert ten["eval_overrides"] == {**two["eval_overrides"], "libero": {"suite": "libero_object", "episodes": 10}}


@pytest.mark.parametrize(
    "files, pattern",
    [
        ({"a.yaml": "base: a.yaml\n"}, r"a\.yaml: its bases form a cycle: .*a\.yaml -> .*a\.yaml"),
        (
            {"a.yaml": "base: b.yaml\n", "b.yaml": "base: a.yaml\nepisodes: 2\n"},
            r"its bases form a cycle: .*a\.yaml -> .*b\.yaml -> .*a\.yaml",
        ),
        ({"a.yaml": "base: nope.yaml\nepisodes: 2\n"}, r"a\.yaml: its base .*nope\.yaml is not found"),
        ({"a.yaml": "base: [b.yaml, c.yaml]\n"}, r"base must name one YAML preset"),
        (
            {"a.yaml": "base: b.yaml\nepisodes: 2\n", "b.yaml": "episdoes: 3\n"},
            r"a\.yaml: its base .*b\.yaml does not fit MetaWorldDataConfig .*'episdoes' \(did you mean 'episodes'\?\)",
        ),
        (
            {"a.yaml": "base: b.yaml\nepisdoes: 2\n", "b.yaml": "episodes: 3\n"},
            r"unknown config key 'episdoes' \(did you mean 'episodes'\?\)",
        ),
    ],
    ids=["self_cycle", "cycle", "missing_base", "two_bases", "unknown_key_in_base", "unknown_key_in_child"],
)
def test_bad_bases_are_one_line_errors_naming_the_files(tmp_path, files, pattern):
    for name, text in files.items():
        _write(tmp_path, name, text)
    with pytest.raises(ConfigError, match=pattern) as err:
        load_config(MetaWorldDataConfig, tmp_path / "a.yaml")
    assert "\n" not in str(err.value)


def test_a_base_of_another_commands_preset_is_refused(tmp_path, capsys):
    child = _write(tmp_path, "forward.yaml", f"base: {ROOT / 'configs/tokenizer/tiny.yaml'}\nout_dir: x\n")
    with pytest.raises(
        ConfigError,
        match=r"tokenizer/tiny\.yaml does not fit TrainForwardConfig \(a preset of "
        r"another command\?\).*'model\.point_embedding'",
    ):
        load_config(TrainForwardConfig, child)
    assert main(["train", "forward", "--config", str(child)]) == 2
    assert "does not fit TrainForwardConfig" in capsys.readouterr().err


# ---------------------------------------------------------------------- config show


def test_config_show_names_the_level_that_set_each_key_and_loads_back(tmp_path, capsys):
    argv = ["config", "show", "--config", "configs/forward/tiny.yaml", "--train.steps", "7"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    lines = {line.split("#")[0].strip(): line.rsplit("# ", 1)[-1] for line in out.splitlines() if ":" in line}
    assert out.startswith("# amplify-wm train forward\n")
    assert lines["hidden: 128"] == "configs/common/tiny.yaml"  # from the base
    assert lines["layers: 4"] == "configs/forward/tiny.yaml"  # the preset's own
    assert lines["steps: 7"] == "override" and lines["batch_size: 32"] == "configs/common/tiny.yaml"
    assert lines["name: minilm"] == "default"
    # The printed YAML is the resolved config itself.
    shown = _write(tmp_path, "shown.yaml", out)
    assert load_config(TrainForwardConfig, shown) == load_config(
        TrainForwardConfig, "configs/forward/tiny.yaml", ["--train.steps", "7"]
    )
    assert "base" not in yaml.safe_load(out)


def test_config_show_of_a_partial_preset_needs_its_command(capsys):
    assert main(["config", "show", "--config", "configs/common/tiny.yaml"]) == 2
    assert "fits the configs of several commands" in capsys.readouterr().err
    assert main(["config", "show", "train", "inverse", "--config", "configs/common/tiny.yaml"]) == 0
    assert capsys.readouterr().out.startswith("# amplify-wm train inverse\n# TrainInverseConfig resolved")
    assert main(["config", "show", "tracks", "--config", "configs/nope.yaml"]) == 2
    assert "config file not found: configs/nope.yaml" in capsys.readouterr().err


def test_config_show_infers_the_command_of_a_preset_several_configs_accept():
    assert preset_command("configs/regressor/tiny.yaml", commands=COMMANDS) == ("train", "regressor")
    assert preset_command("configs/tracks/sim.yaml", commands=COMMANDS) == ("tracks",)
    assert load_config(TracksConfig, "configs/tracks/sim.yaml").out_dir == "data/tracks/sim"
