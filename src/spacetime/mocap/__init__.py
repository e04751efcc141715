"""Motion capture in: read a clip (BVH), fit it to a character, read its contacts, and track it.

    import spacetime as st
    scene, imported = st.mocap.import_clip("walk.bvh", character="humanoid")
    # or by hand:
    clip = st.read_bvh("walk.bvh").window(0.0, 2.0)
    fit = st.fit_clip(st.characters.humanoid(), clip)

A scene tracks a clip with a ``[clip]`` table (the file, its window, the skeleton convention or a
user's joint map) and ``[[objective]] term = "track"``; its solve is the physically valid motion
nearest to the clip (Popović & Witkin 1999). See docs/theory.md, "Motion capture".
"""

from spacetime.mocap.bvh import Clip, ClipError, read_bvh
from spacetime.mocap.clips import Imported, fit_spec, import_clip, reference_from_fit, reference_of
from spacetime.mocap.contacts import Phase, detect
from spacetime.mocap.fit import Fit, fit_clip
from spacetime.mocap.skeletons import CONVENTIONS, convention_map, marker_map

__all__ = [
    "CONVENTIONS",
    "Clip",
    "ClipError",
    "Fit",
    "Imported",
    "Phase",
    "convention_map",
    "detect",
    "fit_clip",
    "fit_spec",
    "import_clip",
    "marker_map",
    "read_bvh",
    "reference_from_fit",
    "reference_of",
]
