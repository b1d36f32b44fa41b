"""The one exception type every Kirin entry point raises for bad input.

A leaf module (imports nothing): every layer, the ground-floor ``body`` package included, may use it. Messages are
one clear sentence meant for the user (DESIGN.md §11); callers print ``str(err)``, never a traceback.
"""


class KirinError(ValueError):
    """Bad input or an unusable file, with a one-sentence message for the user."""


class Note(str):
    """A message to a ``say`` callback that only tells how Kirin read the request (not a warning): printed like any
    other, shown by the add-on as information rather than as a warning."""
