"""Which joint of a clip is which point of a character: markers and skeleton conventions.

A *marker* is a point of the character, named by a body (its origin: the joint that moves it)
or by a site. A *map* says which clip joint each marker follows: {marker: clip joint}. The
built-in humanoid's markers are its joint centres plus sites at the wrists, the balls of the
feet, the toes and the top of the head; two conventions map them for the common skeletons:

* ``mixamo``: Hips, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase, LeftArm, LeftForeArm, LeftHand,
  Neck, HeadTop_End (a ``mixamorig:`` or similar prefix is ignored);
* ``cmu``: Hips, LeftHip, LeftKnee, LeftAnkle, LeftShoulder, LeftElbow, LeftWrist, Neck, Head
  (the CMU-style naming of Biovision's and many motion banks' files).

A user's map (a scene's ``[clip.map]``) replaces the convention's entries it names, so any
skeleton and any character (a robot's bodies) can be mapped by hand.
"""

from __future__ import annotations

import difflib
import re

from spacetime.mocap.bvh import END, Clip, ClipError

# the humanoid's markers: its bodies' origins (the joints) and sites; and their fitting weights
HUMANOID_WEIGHTS = {
    "pelvis": 2.0,
    "thigh_left": 1.0,
    "thigh_right": 1.0,
    "shank_left": 1.0,
    "shank_right": 1.0,
    "foot_left": 2.0,
    "foot_right": 2.0,
    "ball_left": 1.0,
    "ball_right": 1.0,
    "toe_left": 0.5,
    "toe_right": 0.5,
    "upper_arm_left": 1.0,
    "upper_arm_right": 1.0,
    "forearm_left": 1.0,
    "forearm_right": 1.0,
    "wrist_left": 1.0,
    "wrist_right": 1.0,
    "head": 1.0,
    "head_top": 0.5,
}


def _sides(d: dict) -> dict:
    """Both sides of a convention written for the left: 'Left' ↔ 'Right', '_left' ↔ '_right'."""
    out = {}
    for ours, theirs in d.items():
        out[ours] = theirs
        if ours.endswith("_left"):
            out[ours[: -len("_left")] + "_right"] = tuple(t.replace("Left", "Right") for t in theirs)
    return out


# each marker's candidate clip joints, first found wins
CONVENTIONS = {
    "mixamo": _sides(
        {
            "pelvis": ("Hips",),
            "thigh_left": ("LeftUpLeg",),
            "shank_left": ("LeftLeg",),
            "foot_left": ("LeftFoot",),
            "ball_left": ("LeftToeBase",),
            "toe_left": ("LeftToe_End", "LeftToeBase" + END),
            "upper_arm_left": ("LeftArm",),
            "forearm_left": ("LeftForeArm",),
            "wrist_left": ("LeftHand",),
            "head": ("Neck",),
            "head_top": ("HeadTop_End", "Head" + END),
        }
    ),
    "cmu": _sides(
        {
            "pelvis": ("Hips",),
            "thigh_left": ("LeftHip",),
            "shank_left": ("LeftKnee",),
            "foot_left": ("LeftAnkle",),
            "toe_left": ("LeftAnkle" + END, "LeftToe"),
            "upper_arm_left": ("LeftShoulder",),
            "forearm_left": ("LeftElbow",),
            "wrist_left": ("LeftWrist",),
            "head": ("Neck",),
            "head_top": ("Head" + END,),
        }
    ),
}
# the legs every fit needs: scale (hip to ankle) and heading (hip to hip) come from them
LEGS = ("thigh_left", "shank_left", "foot_left", "thigh_right", "shank_right", "foot_right")


def bare(name: str) -> str:
    """A clip joint's name without a namespace prefix (``mixamorig:Hips`` → ``Hips``)."""
    return re.split(r"[:|]", name)[-1]


def convention_map(clip: Clip, convention: str = "auto") -> tuple[str, dict]:
    """(the convention's name, {marker: clip joint}) for the clip's joints; ``auto`` picks the
    convention that finds the most of its joints in the clip."""
    by_bare = {}
    for n in clip.names:
        by_bare.setdefault(bare(n), n)

    def mapped(conv: dict) -> dict:
        out = {}
        for ours, cands in conv.items():
            hit = next((by_bare[c] for c in cands if c in by_bare), None)
            if hit is not None:
                out[ours] = hit
        return out

    if convention != "auto":
        if convention not in CONVENTIONS:
            raise ClipError(
                f"unknown convention {convention!r}; give one of: auto, " + ", ".join(CONVENTIONS), "convention"
            )
        return convention, mapped(CONVENTIONS[convention])
    scored = sorted(((len(mapped(c)), name) for name, c in CONVENTIONS.items()), reverse=True)
    best = scored[0][1]
    return best, mapped(CONVENTIONS[best])


def marker_map(clip: Clip, convention: str = "auto", user: dict | None = None) -> tuple[str, dict]:
    """The map a fit uses: the convention's, with the user's entries over it ({marker: clip
    joint}; an empty string drops a marker). Names the convention and the user's map checked
    against the clip's joints; the legs must all be mapped."""
    name, m = convention_map(clip, convention)
    for ours, theirs in (user or {}).items():
        if not isinstance(theirs, str):
            raise ClipError(f"give a clip joint's name as a string, got {theirs!r}", f"map.{ours}")
        if theirs == "":
            m.pop(ours, None)
            continue
        if theirs not in clip.names:
            near = [n for n in clip.names if bare(n).lower() == bare(theirs).lower()]
            if not near:  # the nearest by name, a namespace prefix left out
                by_bare = {bare(n): n for n in clip.names}
                near = [by_bare[b] for b in difflib.get_close_matches(bare(theirs), list(by_bare), n=3, cutoff=0.6)]
            if near:
                hint = "did you mean " + " or ".join(repr(n) for n in near) + "?"
            else:
                shown = [n for n in clip.names if not n.endswith(END)]
                hint = (
                    "its joints: " + ", ".join(shown[:24]) + (f", … ({len(shown)} in all)" if len(shown) > 24 else "")
                )
            raise ClipError(f"the clip has no joint {theirs!r}; {hint}", f"map.{ours}")
        m[ours] = theirs
    missing = [leg for leg in LEGS if leg not in m]
    if missing:
        raise ClipError(
            f"{clip.source}: no clip joint found for {', '.join(missing)} (convention {name!r}); "
            'map them in the scene\'s [clip.map] (marker = "ClipJoint") or give --map marker=ClipJoint'
        )
    return (f"{name} with a user's map" if user else name), m
