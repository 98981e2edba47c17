"""The policy branch's ``amplify-wm`` commands (found through the ``amplify_wm.commands`` entry point).

``COMMANDS`` maps command words to their config class; ``dispatch`` runs one. Imports of the
heavy modules happen inside ``dispatch``, so ``amplify-wm --help`` stays fast.
"""

from __future__ import annotations

COMMANDS: dict[tuple[str, ...], type] = {}


def dispatch(cmd: tuple[str, ...], cfg):
    raise KeyError(f"policy has no command {' '.join(cmd)!r}")
