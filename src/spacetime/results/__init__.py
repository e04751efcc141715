"""The result of a solve: arrays, solver statistics, save and load."""

from spacetime.results.motion import STATUSES, Motion

__all__ = ["STATUSES", "Motion"]
