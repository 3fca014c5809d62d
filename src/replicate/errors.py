"""The project's own exceptions: bad input, and an estimator used before it was fitted.

Every check of a user's data or settings (a malformed ``.pts`` file, an unreadable video, a
damaged model file, a trajectory too short to model, a parameter out of range) raises
:class:`InputError` with a message that names the file or the setting at fault and the way out.
It subclasses :class:`ValueError`, so callers that catch ``ValueError`` keep working; the
``replicate`` command prints it as one line, while any other exception (a bug) keeps its traceback.

:class:`NotFittedError` is a mistake of the calling code, not of the data: a model asked to
generate, transform or search before ``fit`` (or ``train``) ran. Like scikit-learn's, it
subclasses both :class:`ValueError` and :class:`AttributeError`; it is not an
:class:`InputError`, so the command shows its traceback.
"""

__all__ = ["InputError", "NotFittedError"]


class InputError(ValueError):
    """A bad input file or setting; the message names it and says what to do."""


class NotFittedError(ValueError, AttributeError):
    """An estimator used before it was fitted; the message names the method to call first."""
