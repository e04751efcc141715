"""Errors a user can cause. Each message names the field, the value and the fix."""


class SpacetimeError(Exception):
    """Base class of every error that spacetime raises on purpose."""


class TaskError(SpacetimeError, ValueError):
    """A task asks for something malformed (a time off the grid, an unknown coordinate, ...)."""

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field
        self.message = message

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


class SceneError(TaskError):
    """A scene file is malformed; ``field`` is the path of the bad entry (``constraint[2].at``)."""


class ModelError(SpacetimeError, ValueError):
    """A character or model file is malformed or unsupported."""


class SolverError(SpacetimeError, RuntimeError):
    """The solver could not be started (bad options, missing plugin)."""
