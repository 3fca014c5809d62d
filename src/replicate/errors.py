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

__all__ = ["InputError", "NotFittedError", "one_line"]


class InputError(ValueError):
    """A bad input file or setting; the message names it and says what to do."""


class NotFittedError(ValueError, AttributeError):
    """An estimator used before it was fitted; the message names the method to call first."""


def one_line(err: BaseException) -> str:
    """An error as one line of text: an :class:`InputError`'s message as it is, an
    :class:`OSError`'s file and reason, and any other exception's message after its type's name."""
    if isinstance(err, OSError) and err.filename and err.strerror:
        return f"{err.filename}: {err.strerror}"
    text = " ".join(str(err).split())
    return text if isinstance(err, InputError) and text else f"{type(err).__name__}: {text}".rstrip(": ")
