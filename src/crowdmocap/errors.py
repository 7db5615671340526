"""Exception hierarchy of crowdmocap.

Every error raised on purpose by the package derives from :class:`CrowdMocapError`
and from the matching built-in exception, so callers may catch either. Messages say
what was expected, what was found and, when known, how to fix it.
"""

from __future__ import annotations


class CrowdMocapError(Exception):
    """Base class of every error raised on purpose by crowdmocap.

    Parameters
    ----------
    message
        What went wrong.
    path
        The file concerned, when there is one.
    hint
        How to fix it, when known.
    """

    def __init__(self, message: str, *, path: str | None = None, hint: str | None = None):
        self.message = message
        self.path = path
        self.hint = hint
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """Return ``<message> (<file>): <hint>`` with the optional parts left out."""
        text = self.message
        if self.path:
            text += f" ({self.path})"
        if self.hint:
            text += f": {self.hint}"
        return text


class InvalidDataError(CrowdMocapError, ValueError):
    """Data that cannot be processed (wrong shape, units, too few samples...)."""


class InvalidFileError(CrowdMocapError, ValueError):
    """A file that cannot be read: corrupted, truncated, or of an unknown format."""


class InputNotFoundError(CrowdMocapError, FileNotFoundError):
    """An input file that does not exist."""


class ConfigError(CrowdMocapError, ValueError):
    """A configuration or overrides file, or an option, that is not valid."""


class OutputExistsError(CrowdMocapError, FileExistsError):
    """An output folder that is not empty and would be overwritten."""


class EstimationError(CrowdMocapError, RuntimeError):
    """An estimate that cannot be made from the data given."""
