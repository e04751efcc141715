"""What the user asks for: constraints, bounds, objectives. Not how it is solved."""

from spacetime.task.objectives import (
    TERMS,
    ObjectiveTerm,
    Reference,
    Track,
    acceleration,
    body_acceleration,
    contact_time,
    duration,
    effort,
    force_rate,
    touchdown_speed,
    track,
)
from spacetime.task.task import At, ContactPhase, During, Task

__all__ = [
    "At",
    "ContactPhase",
    "During",
    "ObjectiveTerm",
    "Reference",
    "TERMS",
    "Task",
    "Track",
    "acceleration",
    "body_acceleration",
    "contact_time",
    "duration",
    "effort",
    "force_rate",
    "touchdown_speed",
    "track",
]
