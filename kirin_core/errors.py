"""The one exception type every Kirin entry point raises for bad input.

A leaf module (imports nothing): every layer, the ground-floor ``body`` package included, may use it. Messages are
one clear sentence meant for the user (DESIGN.md §11); callers print ``str(err)``, never a traceback.
"""


class KirinError(ValueError):
    """Bad input or an unusable file, with a one-sentence message for the user."""
