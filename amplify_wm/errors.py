"""The errors a user can cause, apart from the bugs they can find.

Every expected error - a bad config, bad data, a wrong or foreign checkpoint, missing weights, a
missing tracker, a diverged run - derives from ``UserError``: the command line prints its message
as one line and exits with status 2. Any other exception is a bug in amplify-wm and keeps its
traceback. Each class also derives from the built-in error it refines (``ValueError``,
``FileNotFoundError``, ...), so ``except ValueError`` keeps working for library users.
"""

from __future__ import annotations


class UserError(Exception):
    """An error in what the user gave (config, data, checkpoint, environment), not in amplify-wm."""


class InputError(UserError, ValueError):
    """A command argument or input file that cannot be used (an empty prompt, an image of the wrong size)."""


class InputNotFound(UserError, FileNotFoundError):
    """An input file named by the user does not exist."""


class NonFiniteLoss(UserError, FloatingPointError):
    """Training produced a NaN/inf loss (a diverged run or NaNs in the data); nothing was saved for that step."""


def one_line(err: BaseException) -> str:
    """The message of ``err`` as one line, unwrapping errors re-raised from DataLoader workers.

    A worker's exception comes back as the same type with the worker's traceback in its message
    ("Caught DataError in DataLoader worker process 0. Original Traceback ..."); its last line
    holds the original message.
    """
    text = str(err).strip()
    if "Original Traceback" in text:
        last = text.splitlines()[-1]
        name, sep, message = last.partition(": ")
        text = message if sep and name.split(".")[-1] == type(err).__name__ else last
    return " ".join(text.split("\n"))
