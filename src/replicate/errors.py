"""The project's own exception for bad input.

Every check of a user's data or settings (a malformed ``.pts`` file, an unreadable video, a
damaged model file, a trajectory too short to model, a parameter out of range) raises
:class:`InputError` with a message that names the file or the setting at fault and the way out.
It subclasses :class:`ValueError`, so callers that catch ``ValueError`` keep working; the
``replicate`` command prints it as one line, while any other exception (a bug) keeps its traceback.
"""

__all__ = ["InputError"]


class InputError(ValueError):
    """A bad input file or setting; the message names it and says what to do."""
