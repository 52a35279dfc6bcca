"""User-facing errors: the CLI prints their message on one line, without a traceback."""

from __future__ import annotations


class KinetrackError(ValueError):
    """An input kinetrack cannot use; the message names the problem."""


class DeviceError(KinetrackError):
    """A port that does not exist, cannot be opened or disappeared."""


class FormatError(KinetrackError):
    """A file that is truncated, of the wrong kind or of an unknown version."""


class ProfileError(KinetrackError):
    """An unknown or malformed device profile."""


def user_errors() -> tuple[type[BaseException], ...]:
    """Exceptions that mean "bad input", not "bug": the core's CoreError and ours."""
    from . import _core

    return (KinetrackError, _core.CoreError, FileNotFoundError, PermissionError, IsADirectoryError)
