"""The branches' ``amplify-wm`` commands, found through the ``amplify_wm.commands`` entry-point group.

Each entry point names a module (``policy.commands``, ``video_diffusion.commands``) with ``COMMANDS``
(command words -> config class) and ``dispatch(cmd, cfg)``; one with ``MAIN_JOB_NAME`` also takes
part in the main job. Both the command line (``amplify_wm.cli``) and the main job
(``amplify_wm.commands.main_job``) read them here, so ``amplify_wm`` never imports the branches by name.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import entry_points


def branch_commands() -> dict[tuple[str, ...], object]:
    """Command words -> the installed branch module that answers them."""
    found = {}
    for ep in entry_points(group="amplify_wm.commands"):
        module = import_module(ep.value)
        for words in module.COMMANDS:
            found[tuple(words)] = module
    return found
