"""Editing a motion by hand: ``spacetime edit SCENE`` (the page) and ``Session`` (scripts).

Cohen's spacetime windows (1992): the animator changes what must happen — drags a point, a pose,
a keyframe's time, a contact phase, a weight — and the motion is solved again, warm from the
one on screen, only within a window of time around the edit when the motion is large.
"""

from spacetime.edit.edits import EDITS, apply_edit
from spacetime.edit.session import Session

__all__ = ["EDITS", "Session", "apply_edit"]
