"""What the user asks for: constraints, bounds, objectives. Not how it is solved."""

from spacetime.task.objectives import (
    TERMS,
    ObjectiveTerm,
    acceleration,
    body_acceleration,
    contact_time,
    duration,
    effort,
    force_rate,
    touchdown_speed,
)
from spacetime.task.task import At, ContactPhase, During, Task

__all__ = [
    "At",
    "ContactPhase",
    "During",
    "ObjectiveTerm",
    "TERMS",
    "Task",
    "acceleration",
    "body_acceleration",
    "contact_time",
    "duration",
    "effort",
    "force_rate",
    "touchdown_speed",
]
