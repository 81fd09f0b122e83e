"""The error hierarchy: one root, subclasses that also inherit the matching builtin."""

from __future__ import annotations


class WorkmateError(Exception):
    """Root of every error workmate raises on purpose."""


class FileFormatError(WorkmateError, ValueError):
    """A configuration file (or the same content built in Python) is malformed.

    The message names the source (file path, ``<builtin:name>`` or ``<python>``), the field, what was given and
    what is allowed.
    """

    def __init__(self, source: str, field: str, message: str) -> None:
        self.source = source
        self.field = field
        self.detail = message
        super().__init__(f"{source}: {field}: {message}")


class TaskFileError(FileFormatError):
    """A task file (or a task built in Python) is malformed."""


class SceneFileError(FileFormatError):
    """A scene file (or a scene built in Python) is malformed."""


class UnknownActionError(WorkmateError, ValueError):
    """An observed action names a motion, object or action the task does not have."""


class ConfigError(WorkmateError, ValueError):
    """A configuration value is outside what is allowed."""


class DataNotFoundError(WorkmateError, FileNotFoundError):
    """A data file (recording, third-party data set, model) is not where it was looked for."""


class ArrayInputError(WorkmateError, ValueError):
    """An array given to a function or a step has the wrong shape, or holds values it does not take (NaN).

    The message names the argument, the shape (or value) given and the shape expected.
    """


class ReferencePositionError(WorkmateError, IndexError):
    """A reference position ``j`` is outside the plan it indexes (the message gives the plan and the range)."""
