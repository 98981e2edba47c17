"""``amplify-wm <command>``: the only place that wires the stages together.

    amplify-wm run            [--config configs/main.yaml] [--key value ...]   the main job (every stage, a report)
    amplify-wm data metaworld [--config configs/data/metaworld.yaml] [--key value ...]
    amplify-wm tracks         [--config configs/tracks/sim.yaml] [--key value ...]
    amplify-wm export lerobot --source libero --data data/libero_object --out_dir data/lerobot/libero_object
    amplify-wm viz tracks     [--config ...] [--key value ...]
    amplify-wm train tokenizer --config configs/tokenizer/tiny.yaml [--resume] [--key value ...]
    amplify-wm eval tokenizer  --checkpoint runs/tokenizer/tiny [--key value ...]
    amplify-wm train forward   --config configs/forward/tiny.yaml [--resume] [--key value ...]
    amplify-wm train regressor --config configs/regressor/tiny.yaml [--resume] [--key value ...]
    amplify-wm eval forward    --checkpoint runs/forward/tiny --baseline runs/regressor/tiny
    amplify-wm predict-tracks  --checkpoint runs/forward/tiny --image x.png --prompt "open the door"
    amplify-wm config show [COMMAND] --config configs/forward/tiny.yaml [--key value ...]
                               the resolved preset, each key commented with the file (or override) that set it

Training runs unchanged under ``accelerate launch -m amplify_wm.cli train ...`` on several processes.

Overrides name config fields with dots (``--tracks.tracker opencv``); an unknown key is an error.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import sys

from amplify_wm.commands.export_lerobot import ExportLeRobotConfig
from amplify_wm.commands.forward import EvalForwardConfig, PredictTracksConfig, TrainForwardConfig, TrainRegressorConfig
from amplify_wm.commands.main_job import MainConfig
from amplify_wm.commands.tokenizer import EvalTokenizerConfig, TrainTokenizerConfig
from amplify_wm.commands.viz_tracks import VizTracksConfig
from amplify_wm.config import ConfigError, load_config, read_preset_chain, show_config
from amplify_wm.errors import UserError, one_line
from amplify_wm.extensions import branch_commands
from amplify_wm.sim.record import MetaWorldDataConfig
from amplify_wm.tracks.preprocess import TracksConfig

log = logging.getLogger("amplify_wm")


def _split_config(argv: list[str]) -> tuple[str | None, list[str]]:
    if "--config" in argv:
        i = argv.index("--config")
        if i + 1 >= len(argv):
            raise ConfigError("--config needs a path")
        return argv[i + 1], argv[:i] + argv[i + 2 :]
    for i, a in enumerate(argv):
        if a.startswith("--config="):
            return a.split("=", 1)[1], argv[:i] + argv[i + 1 :]
    return None, argv


@dataclasses.dataclass
class ShowConfig:
    """``amplify-wm config show [COMMAND] --config FILE [--key value ...]``: the config that COMMAND
    (e.g. ``train forward``) would run with, as YAML, each key commented with the preset file (the
    one named or one of its bases), ``override`` or ``default`` that set it. Without COMMAND it is
    the one command whose config accepts the preset (where several do, the one the preset's folder
    names: configs/regressor/ -> train regressor)."""


COMMANDS = {  # command words -> its config class
    ("run",): MainConfig,
    ("data", "metaworld"): MetaWorldDataConfig,
    ("tracks",): TracksConfig,
    ("export", "lerobot"): ExportLeRobotConfig,
    ("viz", "tracks"): VizTracksConfig,
    ("train", "tokenizer"): TrainTokenizerConfig,
    ("eval", "tokenizer"): EvalTokenizerConfig,
    ("train", "forward"): TrainForwardConfig,
    ("train", "regressor"): TrainRegressorConfig,
    ("eval", "forward"): EvalForwardConfig,
    ("predict-tracks",): PredictTracksConfig,
    ("config", "show"): ShowConfig,
}


def preset_command(path: str, overrides: list[str] | None = None, commands: dict | None = None) -> tuple[str, ...]:
    """The command a preset is for: the one whose config accepts it, or where several do (a
    regressor preset also fits `train forward`), the one named by the preset's folder."""
    commands = commands if commands is not None else _commands()[0]
    read_preset_chain(path)  # a missing file, bad YAML or a cycle of bases: its own error, not "fits nothing"
    fits = []
    for words, cls in commands.items():
        if cls is ShowConfig:
            continue
        try:
            load_config(cls, path, overrides)
            fits.append(words)
        except UserError:
            pass
    if len(fits) == 1:
        return fits[0]
    # Several fit (a preset that sets only a few keys): the one whose words name its folders most
    # (configs/tracks/ -> tracks, configs/experiments/ -> experiment policy), then the shortest.
    folders = set(os.path.normpath(path).split(os.sep)[:-1])
    score = {c: sum(w in folders or w + "s" in folders for w in c) for c in fits}
    best = sorted((c for c in fits if score[c] == max(score.values()) > 0), key=len)
    if len(best) == 1 or (len(best) > 1 and len(best[0]) < len(best[1])):
        return best[0]
    which = (
        f"fits the configs of several commands ({', '.join(' '.join(c) for c in fits)})"
        if fits
        else "fits no command's config"
    )
    raise ConfigError(f"{path} {which}; name the command: amplify-wm config show train forward --config {path}")


def _show(rest: list[str], commands: dict) -> str:
    """``config show``'s text: the command named (the words before the first ``--``) or inferred."""
    n = next((i for i, a in enumerate(rest) if a.startswith("--")), len(rest))
    words, (path, overrides) = tuple(rest[:n]), _split_config(rest[n:])
    if path is None:
        raise ConfigError("config show needs --config FILE")
    if not words:
        words = preset_command(path, overrides, commands)
    elif words not in commands or words == ("config", "show"):
        raise ConfigError(f"config show: unknown command {' '.join(words)!r}")
    return f"# amplify-wm {' '.join(words)}\n" + show_config(commands[words], path, overrides)


def _commands() -> tuple[dict, dict]:
    """All command words -> config class, and the extension words -> their module."""
    ext = branch_commands()
    merged = dict(COMMANDS)
    for words, module in ext.items():
        if words in COMMANDS:
            raise RuntimeError(f"extension {module.__name__} redefines the command {' '.join(words)!r}")
        merged[words] = module.COMMANDS[words]
    return merged, ext


def _dispatch(cmd: tuple[str, ...], cfg, ext: dict | None = None):
    if ext and cmd in ext:
        return ext[cmd].dispatch(cmd, cfg)
    if cmd == ("run",):
        from amplify_wm.commands.main_job import run_main

        return run_main(cfg)
    if cmd == ("data", "metaworld"):
        from amplify_wm.sim.record import generate_dataset

        return generate_dataset(cfg)
    if cmd == ("export", "lerobot"):
        from amplify_wm.commands.export_lerobot import export_lerobot

        return export_lerobot(cfg)
    if cmd == ("tracks",):
        from amplify_wm.tracks.preprocess import run_tracks

        return run_tracks(cfg)
    if cmd == ("train", "tokenizer"):
        from amplify_wm.commands.tokenizer import train_tokenizer

        return train_tokenizer(cfg)
    if cmd == ("eval", "tokenizer"):
        from amplify_wm.commands.tokenizer import eval_tokenizer

        return eval_tokenizer(cfg)
    if cmd in (("train", "forward"), ("train", "regressor"), ("eval", "forward"), ("predict-tracks",)):
        from amplify_wm.commands import forward

        run = {
            ("train", "forward"): forward.train_forward,
            ("train", "regressor"): forward.train_regressor,
            ("eval", "forward"): forward.eval_forward,
            ("predict-tracks",): forward.predict_tracks,
        }[cmd]
        return run(cfg)
    from amplify_wm.commands.viz_tracks import visualize_tracks

    return {"written": str(visualize_tracks(cfg))}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    rank = int(os.environ.get("RANK", "0"))  # set by accelerate launch / torchrun
    logging.basicConfig(
        level=logging.INFO if rank == 0 else logging.WARNING, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    logging.getLogger("OpenGL").setLevel(logging.WARNING)  # "No OpenGL_accelerate module" is noise
    commands, ext = _commands()  # the branches' commands too (policy, video_diffusion)
    usage = "usage: amplify-wm {" + " | ".join(" ".join(c) for c in commands) + "} [--config FILE] [--key value ...]"
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        branch_words = [" ".join(c) for c in ext]
        if branch_words:
            print("Commands of the installed branches: " + ", ".join(branch_words) + "\n")
        print(usage)
        return 0
    cmd = None
    for c in sorted(commands, key=len, reverse=True):
        if tuple(argv[: len(c)]) == c:
            cmd = c
            break
    if cmd is None:
        print(f"error: unknown command {' '.join(argv[:2])!r}\n{usage}", file=sys.stderr)
        return 2
    rest = argv[len(cmd) :]
    if rest and rest[0] in ("-h", "--help"):
        cls = commands[cmd]
        print(f"{usage}\n\n{cls.__doc__}\nfields (dotted overrides):")
        from amplify_wm.config import to_dict

        print(json.dumps(to_dict(cls()), indent=2))
        return 0
    try:
        if cmd == ("config", "show"):  # prints a preset instead of running a command
            print(_show(rest, commands), end="")
            return 0
        path, overrides = _split_config(rest)
        if cmd[0] == "train" and "--resume" in overrides:  # shorthand for --train.resume true
            overrides = [a for a in overrides if a != "--resume"] + ["--train.resume", "true"]
        cfg = load_config(commands[cmd], path, overrides)
        result = _dispatch(cmd, cfg, ext)
    except UserError as err:  # expected: bad config, data, checkpoint, weights; one line, the last thing printed
        if os.environ.get("AMPLIFY_DEBUG"):  # the full traceback, for bug reports
            raise
        sys.stdout.flush()
        print(f"error: {one_line(err)}", file=sys.stderr, flush=True)
        return 2
    # Anything else is a bug in amplify-wm: it propagates with its traceback.
    if rank == 0:
        print(json.dumps(result, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
