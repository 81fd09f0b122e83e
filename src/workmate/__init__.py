"""workmate: human-robot collaboration on assembly tasks (plan recognition, trajectory prediction, safe control).

The subpackages hold the public API (:mod:`workmate.task`, :mod:`workmate.perception`, :mod:`workmate.recognition`,
:mod:`workmate.prediction`, :mod:`workmate.planning`, :mod:`workmate.control`, :mod:`workmate.scene`,
:mod:`workmate.sim`); this package re-exports the error hierarchy (every error workmate raises on bad input is a
:class:`WorkmateError` and also the matching builtin) and gives ``__version__``.
"""

from importlib.metadata import PackageNotFoundError, version

from workmate.errors import (
    ArrayInputError,
    ConfigError,
    DataNotFoundError,
    FileFormatError,
    ReferencePositionError,
    SceneFileError,
    TaskFileError,
    UnknownActionError,
    WorkmateError,
)

try:
    #: The installed distribution's version (pyproject.toml's ``project.version``).
    __version__ = version("workmate")
except PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "ArrayInputError",
    "ConfigError",
    "DataNotFoundError",
    "FileFormatError",
    "ReferencePositionError",
    "SceneFileError",
    "TaskFileError",
    "UnknownActionError",
    "WorkmateError",
    "__version__",
]
