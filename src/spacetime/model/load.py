"""Load an MJCF or URDF file into a ``Tree`` through MuJoCo's own parser and compiler.

The robot is read as the file defines it, so that q is exactly MuJoCo's ``qpos`` and the inverse
dynamics are exactly ``mj_inverse``'s smooth part (its constraint forces — contacts, joint limits,
dry friction — are the task's business): bodies, inertias, joints with their ``ref``, armature,
damping and springs, gravity compensation, fixed tendons' springs and dampers, and what each
actuator can give (gear × ctrlrange, gear × forcerange, the joint's actuatorfrcrange).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from spacetime.core import quaternion
from spacetime.core.errors import ModelError
from spacetime.model.tree import Body, Geom, Joint, Tree

_TYPES = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}  # mjtJoint
_GEOMS = {2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder", 6: "box", 7: "mesh"}  # mjtGeom
_NDOF = {0: 6, 1: 3, 2: 1, 3: 1}

PASSIVE = ("model", "ignore")
FRICTIONLOSS = ("reserve", "ignore")
ACTUATORS = ("limits", "unlimited")


def load_character(
    path=None,
    name: str | None = None,
    passive: str = "model",
    frictionloss: str = "reserve",
    actuators: str = "limits",
    menagerie: str | None = None,
    entry: str | None = None,
) -> Tree:
    """A character from an MJCF (.xml) or URDF (.urdf) file, as the file defines it.

    Bodies, masses, centres of mass, inertia tensors, joints (axes, anchors, ``ref``, limits),
    sites (as named points), gravity and the visual geoms are read from MuJoCo's compiled model;
    bodies that URDF joins by fixed joints are merged by MuJoCo's compiler. q is MuJoCo's qpos.
    A joint is actuated when an actuator drives it (every joint, when the file has none).

    ``passive``: "model" (the default) keeps the joints' armature, damping and springs
    (``stiffness``, ``springref``), bodies' ``gravcomp`` and fixed tendons' springs and dampers
    in the dynamics, as MuJoCo has them; "ignore" drops them (the motion is then valid for a
    robot without them, and the MuJoCo check of the file says by how much it is not for this one).

    ``frictionloss`` (MuJoCo's dry joint friction, a constraint force of at most that size
    opposing the motion): "reserve" (the default) plans without it but keeps that much of every
    actuator's range in reserve, so the actuators can always overcome it; "ignore" plans with the
    whole range.

    ``actuators``: "limits" (the default) bounds each joint's generalized force by what its
    actuators can give — gear × gain × ctrlrange and gear × forcerange, summed over the motors on
    the joint, within the joint's actuatorfrcrange; "unlimited" drops the bounds.

    ``menagerie`` instead of a path: a MuJoCo Menagerie robot by name ("unitree_go2"; ``entry``
    one of its files, the robot alone by default), from the mujoco-menagerie package's cache.
    """
    if (path is None) == (menagerie is None):
        raise ModelError("give a model file or menagerie = a Menagerie robot's name, not both or neither")
    if menagerie is not None:
        from spacetime.model.menagerie import menagerie_file

        path = menagerie_file(menagerie, entry)
    elif entry is not None:
        raise ModelError("entry names a file of a Menagerie robot; give menagerie= too")
    for key, value, allowed in (
        ("passive", passive, PASSIVE),
        ("frictionloss", frictionloss, FRICTIONLOSS),
        ("actuators", actuators, ACTUATORS),
    ):
        if value not in allowed:
            raise ModelError(f"{key} = {value!r} is not one of " + ", ".join(repr(a) for a in allowed))
    m, mujoco = _compiled(path)
    p = Path(path)
    _refuse_unmodelled(m, mujoco, p.name, passive)
    driven, ranges, servos = _actuation(m, mujoco, p.name, actuators == "limits")
    bodies = [_body(m, i, driven, ranges, servos, passive, frictionloss, actuators, p.name) for i in range(1, m.nbody)]
    off = int(m.opt.disableflags)
    gravity_off = off & int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    g = (0.0, 0.0, 0.0) if gravity_off else tuple(float(v) for v in m.opt.gravity)
    if gravity_off:  # MuJoCo's gravity compensation goes with gravity
        bodies = [replace(b, gravcomp=0.0) for b in bodies]
    planar = all(
        j.type == "slide" and abs(j.axis[1]) < 1e-12 or j.type == "hinge" and abs(abs(j.axis[1]) - 1) < 1e-12
        for b in bodies
        for j in b.joints
    )
    bodies, radii, on_geoms = _geom_points(m, mujoco, bodies)
    options = (("passive", passive), ("frictionloss", frictionloss), ("actuators", actuators))
    source = (("menagerie", menagerie),) + ((("entry", entry),) if entry else ()) if menagerie else ()
    tree = Tree.make(name or p.stem, bodies, planar=planar)
    return replace(
        tree,
        gravity=g,
        source=str(p.resolve()),
        load_options=source + tuple((k, v) for k, v in options if v != _DEFAULTS[k]),
        tendons=_tendons(m, p.name) if passive == "model" else (),
        point_radii=radii,
        geom_points=on_geoms,
    )


_DEFAULTS = {"passive": "model", "frictionloss": "reserve", "actuators": "limits"}


def _compiled(path):
    """(MjModel, the mujoco module) of the file, or a ModelError saying why not."""
    try:
        import mujoco
    except ImportError:  # pragma: no cover
        raise ModelError("loading MJCF/URDF needs the mujoco package: pip install mujoco") from None
    p = Path(path)
    if not p.exists():
        raise ModelError(f"no such model file {str(p)!r}")
    try:
        return mujoco.MjModel.from_xml_path(str(p)), mujoco
    except ValueError as e:
        msg = " ".join(str(e).split())
        raise ModelError(f"{p.name}: MuJoCo cannot load it: {msg}") from None


def _name(m, kind: str, i: int) -> str:
    return getattr(m, kind)(i).name or f"{kind}{i}"


def _refuse_unmodelled(m, mujoco, file: str, passive: str) -> None:
    """A clear refusal of what the file has and spacetime does not model (rather than a motion
    that is silently valid for another robot)."""
    if m.njnt == 0:
        raise ModelError(f"{file}: has no joints; a character needs at least one")
    if passive == "model" and (m.opt.density > 0 or m.opt.viscosity > 0):
        raise ModelError(
            f"{file}: its medium has density {m.opt.density:g} and viscosity {m.opt.viscosity:g} (MuJoCo's fluid "
            'forces); spacetime does not model them — load with passive="ignore" to plan in a vacuum'
        )
    if m.neq:
        kinds = sorted({mujoco.mjtEq(int(t)).name[5:].lower() for t in m.eq_type})
        raise ModelError(
            f"{file}: has {m.neq} equality constraint(s) ({', '.join(kinds)}, e.g. {_name(m, 'eq', 0)!r}); "
            "spacetime does not model closed loops or welds yet — load a model without them"
        )
    for t in range(m.ntendon):
        adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
        fixed = all(int(m.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT) for w in range(adr, adr + num))
        busy = m.tendon_limited[t] or (passive == "model" and (m.tendon_stiffness[t] or m.tendon_damping[t]))
        if not fixed and busy:
            raise ModelError(
                f"{file}: tendon {_name(m, 'tendon', t)!r} is a spatial tendon with a limit, spring or damper; "
                "spacetime models fixed tendons only"
            )
        if m.tendon_limited[t]:
            raise ModelError(
                f"{file}: tendon {_name(m, 'tendon', t)!r} has a length range; spacetime does not model tendon "
                "limits yet — remove limited/range from the tendon"
            )
        if m.tendon_frictionloss[t]:
            raise ModelError(
                f"{file}: tendon {_name(m, 'tendon', t)!r} has frictionloss {m.tendon_frictionloss[t]:g}; "
                "spacetime does not model tendon friction — remove it from the tendon"
            )


def _actuation(m, mujoco, file: str, limits: bool = True):
    """(the joints some actuator drives, {joint: (lower, upper) generalized force or None}).

    A motor (fixed gain, no bias) on a hinge or slide gives gear · force with force = gain · ctrl
    within ctrlrange and within forcerange; several motors on one joint add up. Anything else is
    refused with the actuator's name (spacetime's forces are the joints' own), unless ``limits``
    is off: then every joint an actuator reaches, through a fixed tendon too, is driven freely."""
    driven: set[int] = set()
    ranges: dict[int, tuple[float, float] | None] = {}
    servos: dict[int, tuple[float, float, float, float]] = {}
    joint_trn = (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))
    for a in range(m.nu):
        aname = _name(m, "actuator", a)
        tendon = int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_TENDON)
        if tendon and not limits:  # each joint the tendon pulls on is driven on its own, freely
            t = int(m.actuator_trnid[a, 0])
            wraps = range(int(m.tendon_adr[t]), int(m.tendon_adr[t] + m.tendon_num[t]))
            if all(int(m.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT) for w in wraps):
                for w in wraps:
                    driven.add(int(m.wrap_objid[w]))
                    ranges[int(m.wrap_objid[w])] = None
                continue
        if int(m.actuator_trntype[a]) not in joint_trn:
            what = mujoco.mjtTrn(int(m.actuator_trntype[a])).name[6:].lower()
            raise ModelError(
                f"{file}: actuator {aname!r} drives a {what}; spacetime models actuators on joints only "
                f"(a {what} actuator spreads one force over several degrees of freedom) — "
                'load with actuators="unlimited" to drive each of its joints freely'
                if what == "tendon"
                else f"{file}: actuator {aname!r} drives a {what}; spacetime models actuators on joints only"
            )
        j = int(m.actuator_trnid[a, 0])
        driven.add(j)
        if int(m.jnt_type[j]) not in (2, 3):
            # a motor on a ball joint: spacetime drives all three of its degrees of freedom
            if limits and (m.actuator_ctrllimited[a] or m.actuator_forcelimited[a]):
                raise ModelError(
                    f"{file}: actuator {aname!r} is limited and drives the {_TYPES[int(m.jnt_type[j])]} joint "
                    f"{_name(m, 'joint', j)!r}; spacetime bounds actuators on hinge and slide joints only — "
                    'load with actuators="unlimited"'
                )
            ranges[j] = None
            continue
        gain_fixed = int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
        no_bias = int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
        dyn = int(m.actuator_dyntype[a])
        plain_dyn = dyn in (
            int(mujoco.mjtDyn.mjDYN_NONE),
            int(mujoco.mjtDyn.mjDYN_FILTER),
            int(mujoco.mjtDyn.mjDYN_FILTEREXACT),
        )
        affine = int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
        if limits and not (gain_fixed and (no_bias or affine) and plain_dyn):
            raise ModelError(
                f"{file}: actuator {aname!r} is a muscle or an actuator with a state of its own; spacetime "
                'bounds motors and position/velocity servos only — load with actuators="unlimited" to drive '
                "its joint without bounds"
            )
        if not limits:
            ranges[j] = None
            continue
        gear = float(m.actuator_gear[a, 0])
        clamp = m.actuator_ctrllimited[a] and not int(m.opt.disableflags) & int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
        g0 = float(m.actuator_gainprm[a, 0])
        lo, hi = -np.inf, np.inf
        if m.actuator_forcelimited[a]:
            lo, hi = float(m.actuator_forcerange[a, 0]), float(m.actuator_forcerange[a, 1])
        b0, b1, b2 = (float(v) for v in m.actuator_biasprm[a, :3]) if affine else (0.0, 0.0, 0.0)
        if affine and (b1 or b2):
            # force = g0 ctrl + b0 + b1 L + b2 L̇ with L = gear q: within ctrlrange, τ = gear force
            # keeps lo ≤ τ − gear² (b1 q + b2 q̇) ≤ hi, hi and lo gear (g0 ctrlrange + b0)
            if j in servos or j in ranges:
                raise ModelError(
                    f"{file}: joint {_name(m, 'joint', j)!r} has a servo ({aname!r}) and another actuator; "
                    'spacetime bounds one servo per joint — load with actuators="unlimited"'
                )
            if clamp:
                c = sorted(gear * (g0 * float(v) + b0) for v in m.actuator_ctrlrange[a])
                servos[j] = (-(gear**2) * b1, -(gear**2) * b2, c[0], c[1])
            r = tuple(sorted((gear * lo, gear * hi))) if np.isfinite(lo) and np.isfinite(hi) else None
            ranges[j] = r
            continue
        if clamp:
            c = sorted(g0 * float(v) + b0 for v in m.actuator_ctrlrange[a])
            lo, hi = max(lo, c[0]), min(hi, c[1])
        r = tuple(sorted((gear * lo, gear * hi))) if np.isfinite(lo) and np.isfinite(hi) else None
        if j in servos:
            raise ModelError(
                f"{file}: joint {_name(m, 'joint', j)!r} has a servo and another actuator ({aname!r}); "
                'spacetime bounds one servo per joint — load with actuators="unlimited"'
            )
        if j in ranges:
            prev = ranges[j]
            ranges[j] = None if prev is None or r is None else (prev[0] + r[0], prev[1] + r[1])
        else:
            ranges[j] = r
    for j in list(ranges):
        if m.jnt_actfrclimited[j]:
            jl, jh = (float(v) for v in m.jnt_actfrcrange[j])
            r = ranges[j]
            ranges[j] = (jl, jh) if r is None else (max(r[0], jl), min(r[1], jh))
    return driven, ranges, servos


def _geom_points(m, mujoco, bodies: list) -> tuple[list, tuple]:
    """Contact points on the file's collision geoms (those with a contype or conaffinity, or in one
    of its explicit ``<contact><pair>``s), named
    after the geom (an unnamed one ``geom<id>``) and added to its body's named points, which a
    contact phase then names like any site: a sphere is its centre, rolling on the ground at its
    radius below (a point with a radius); a capsule the lower of its two end spheres, or both
    (``_0``, ``_1``) when it lies at less than 45° to the ground in the rest pose; a box the four
    corners of its face that looks down in the rest pose (``_0`` … ``_3``: a sole with its support
    area, which resists turning about the vertical); a cylinder the four points of its lower
    rim (steep) or its lower edge's two ends (lying); a mesh the four lowest vertices that span
    it most (within 2 mm of its lowest). A name a site already has is left to the site.
    Returns (bodies with their points, ((point, radius), …), ((point, body name), …))."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)  # the rest pose (qpos0)
    taken = {n for b in bodies for n, _ in b.points}
    extra: dict[int, list] = {}
    radii, on_geoms = [], []
    G = mujoco.mjtGeom
    paired = {int(g) for g in m.pair_geom1} | {int(g) for g in m.pair_geom2}
    for g in range(m.ngeom):
        b = int(m.geom_bodyid[g])
        if b == 0 or not (m.geom_contype[g] or m.geom_conaffinity[g] or g in paired):
            continue
        name = m.geom(g).name or f"geom{g}"
        t = int(m.geom_type[g])
        size = np.asarray(m.geom_size[g], float)
        pos = np.asarray(m.geom_pos[g], float)
        R = quaternion.matrix(m.geom_quat[g])  # geom frame in the body frame
        down = d.xmat[b].reshape(3, 3).T @ np.array([0.0, 0.0, -1.0])  # the world's down, body frame
        pts: list[tuple[str, np.ndarray, float]] = []
        if t == int(G.mjGEOM_SPHERE):
            pts = [(name, pos, size[0])]
        elif t == int(G.mjGEOM_CAPSULE):
            axis = R[:, 2]
            ends = [pos + size[1] * axis, pos - size[1] * axis]
            if abs(axis @ down) > np.cos(np.pi / 4):
                pts = [(name, max(ends, key=lambda e: e @ down), size[0])]
            else:
                pts = [(f"{name}_{i}", e, size[0]) for i, e in enumerate(ends)]
        elif t == int(G.mjGEOM_BOX):
            normals = [(s_ * R[:, i], i, s_) for i in range(3) for s_ in (1.0, -1.0)]
            _, i, sign = max(normals, key=lambda n: n[0] @ down)
            a, c = [k for k in range(3) if k != i]
            corners = []
            for sa, sc in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
                local = np.zeros(3)
                local[i], local[a], local[c] = sign * size[i], sa * size[a], sc * size[c]
                corners.append(pos + R @ local)
            pts = [(f"{name}_{k}", p, 0.0) for k, p in enumerate(corners)]
        elif t == int(G.mjGEOM_CYLINDER):
            axis = R[:, 2]
            if abs(axis @ down) > np.cos(np.pi / 4):
                centre = pos + size[1] * axis * np.sign(axis @ down)
                e1 = R[:, 0]
                e2 = R[:, 1]
                rim = [centre + size[0] * (ca_ * e1 + sa_ * e2) for ca_, sa_ in ((1, 0), (0, 1), (-1, 0), (0, -1))]
                pts = [(f"{name}_{k}", p, 0.0) for k, p in enumerate(rim)]
            else:
                side = down - (down @ axis) * axis
                side /= np.linalg.norm(side)
                pts = [
                    (f"{name}_{k}", pos + sgn * size[1] * axis + size[0] * side, 0.0) for k, sgn in enumerate((1, -1))
                ]
        elif t == int(G.mjGEOM_MESH):
            k = int(m.geom_dataid[g])
            v = np.asarray(m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]], float)
            v = pos + v @ R.T  # body frame
            depth = v @ down
            low = v[depth >= depth.max() - 2e-3]
            e1 = np.array([1.0, 0.0, 0.0]) - down[0] * down
            if np.linalg.norm(e1) < 1e-6:
                e1 = np.array([0.0, 1.0, 0.0]) - down[1] * down
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(down, e1)
            picks = []
            for u in (e1 + e2, -e1 + e2, -e1 - e2, e1 - e2):
                p = low[int(np.argmax(low @ u))]
                if not any(np.allclose(p, q) for q in picks):
                    picks.append(p)
            pts = [(f"{name}_{i}", p, 0.0) for i, p in enumerate(picks)]
        for n, local, r in pts:
            if n in taken:
                continue
            taken.add(n)
            extra.setdefault(b - 1, []).append((n, tuple(float(x) for x in local)))
            on_geoms.append((n, bodies[b - 1].name))
            if r:
                radii.append((n, float(r)))
    out = [replace(body, points=body.points + tuple(extra.get(i, ()))) for i, body in enumerate(bodies)]
    return out, tuple(radii), tuple(on_geoms)


def _springs_and_dampers(m) -> tuple[bool, bool]:
    """Whether the file's springs and dampers act (its option flags can disable either)."""
    import mujoco

    off = int(m.opt.disableflags)
    return not off & int(mujoco.mjtDisableBit.mjDSBL_SPRING), not off & int(mujoco.mjtDisableBit.mjDSBL_DAMPER)


def _tendons(m, file: str) -> tuple:
    """Fixed tendons with a spring, damper or armature: (name, ((qpos index, dof index, coef), …),
    stiffness, (lower, upper) springlength, damping, armature)."""
    out = []
    springs, dampers = _springs_and_dampers(m)
    for t in range(m.ntendon):
        k = float(m.tendon_stiffness[t]) if springs else 0.0
        b = float(m.tendon_damping[t]) if dampers else 0.0
        arm = float(m.tendon_armature[t]) if hasattr(m, "tendon_armature") else 0.0
        if not (k or b or arm):
            continue
        adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
        terms = tuple(
            (int(m.jnt_qposadr[m.wrap_objid[w]]), int(m.jnt_dofadr[m.wrap_objid[w]]), float(m.wrap_prm[w]))
            for w in range(adr, adr + num)
        )
        lo, hi = (float(v) for v in m.tendon_lengthspring[t])
        out.append((_name(m, "tendon", t), terms, k, (lo, hi), b, arm))
    return tuple(out)


def _body(
    m, i: int, driven: set, ranges: dict, servos: dict, passive: str, frictionloss: str, actuators: str, file: str
) -> Body:
    """Body i of the compiled model: mass, centre of mass, inertia (in the body frame), joints,
    sites as named points, visual geoms, gravity compensation."""
    bname = m.body(i).name or f"body{i}"
    joints = tuple(
        _joint(m, j, driven, ranges, servos, passive, frictionloss, actuators, file)
        for j in range(m.body_jntadr[i], m.body_jntadr[i] + m.body_jntnum[i])
    )
    R = quaternion.matrix(m.body_iquat[i])
    inertia = R @ np.diag(m.body_inertia[i]) @ R.T
    if m.body_mass[i] <= 0 and joints:
        raise ModelError(f"{file}: body {bname!r} has a joint and no mass; give it an <inertial> or a geom with mass")
    points = tuple(
        (m.site(s).name or f"site{s}", tuple(float(v) for v in m.site_pos[s]))
        for s in range(m.nsite)
        if m.site_bodyid[s] == i
    )
    return Body(
        bname,
        int(m.body_parentid[i]) - 1,
        tuple(float(v) for v in m.body_pos[i]),
        float(m.body_mass[i]),
        tuple(float(v) for v in m.body_ipos[i]),
        tuple(tuple(float(v) for v in row) for row in inertia),
        joints,
        tuple(float(v) for v in m.body_quat[i]),
        points,
        geoms=geoms_of(m, i),
        gravcomp=float(m.body_gravcomp[i]) if passive == "model" else 0.0,
    )


def _joint(
    m, j: int, driven: set, ranges: dict, servos: dict, passive: str, frictionloss: str, actuators: str, file: str
) -> Joint:
    """Joint j: type, axis, anchor, ref, range, passive mechanics, actuator range."""
    jname = m.joint(j).name or f"joint{j}"
    t = int(m.jnt_type[j])
    dof, nd = int(m.jnt_dofadr[j]), _NDOF[t]
    qadr = int(m.jnt_qposadr[j])
    limits = None
    if m.jnt_limited[j] and t in (2, 3):
        limits = tuple(float(v) for v in m.jnt_range[j])
    elif m.jnt_limited[j] and t == 1:  # a ball joint's range is its largest rotation angle
        limits = (0.0, float(m.jnt_range[j][1]))
    axis = tuple(float(v) for v in m.jnt_axis[j])
    anchor = tuple(float(v) for v in m.jnt_pos[j])
    # a file without actuators: every joint driven but a free one (nothing pushes a body through
    # the air); otherwise the joints its actuators drive
    actuated = j in driven if driven else _TYPES[t] != "free"
    extra: dict = {}
    if t in (2, 3):
        extra["ref"] = float(m.qpos0[qadr])
    springs, dampers = _springs_and_dampers(m)
    if passive == "model":
        extra["armature"] = float(m.dof_armature[dof])
        extra["damping"] = float(m.dof_damping[dof]) if dampers else 0.0
        if any(m.dof_armature[dof : dof + nd] != m.dof_armature[dof]) or any(
            m.dof_damping[dof : dof + nd] != m.dof_damping[dof]
        ):  # pragma: no cover - MuJoCo sets them per joint
            raise ModelError(f"{file}: joint {jname!r} has different armature or damping on its degrees of freedom")
        if m.jnt_stiffness[j] and springs and t in (0, 1):
            raise ModelError(
                f"{file}: the {_TYPES[t]} joint {jname!r} has stiffness {m.jnt_stiffness[j]:g}; spacetime models "
                'springs on hinge and slide joints only — load with passive="ignore" or remove it'
            )
        if t in (2, 3):
            extra["stiffness"] = float(m.jnt_stiffness[j]) if springs else 0.0
            extra["springref"] = float(m.qpos_spring[qadr])
    force_range = ranges.get(j) if actuators == "limits" and driven else None
    servo = servos.get(j) if actuators == "limits" else None
    fl = float(m.dof_frictionloss[dof])
    if fl and frictionloss == "reserve":
        if not actuated:
            raise ModelError(
                f"{file}: joint {jname!r} has frictionloss {fl:g} and no actuator to overcome it; "
                'load with frictionloss="ignore" to plan without it'
            )
        extra["frictionloss"] = fl
        if force_range is not None:
            lo, hi = force_range[0] + fl, force_range[1] - fl
            if lo > hi:
                raise ModelError(
                    f"{file}: joint {jname!r}: its actuators give {force_range[0]:g} to {force_range[1]:g}, less than "
                    f'its frictionloss {fl:g} either way; load with frictionloss="ignore"'
                )
            force_range = (lo, hi)
        if servo is not None:
            a, b, lo, hi = servo
            if lo + fl > hi - fl:
                raise ModelError(
                    f"{file}: joint {jname!r}: its servo reaches {hi - lo:g} N·m (or N) across, less than twice "
                    f'its frictionloss {fl:g}, so it cannot always overcome it; load with frictionloss="ignore"'
                )
            servo = (a, b, lo + fl, hi - fl)
    return Joint(
        jname, _TYPES[t], axis, anchor, limits, actuated=actuated, force_range=force_range, servo=servo, **extra
    )


def geoms_of(m, body: int) -> tuple[Geom, ...]:
    """The body's visual shapes: its geoms in groups 0–2 (those MuJoCo's viewer shows by
    default; group 3 and up usually hold collision proxies), planes and height fields left out."""
    out = []
    for g in np.flatnonzero(m.geom_bodyid == body):
        t = _GEOMS.get(int(m.geom_type[g]))
        if t is None or m.geom_group[g] >= 3:
            continue
        rgba = m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]
        verts: tuple = ()
        faces: tuple = ()
        if t == "mesh":
            k = int(m.geom_dataid[g])
            v0, nv = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
            f0, nf = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
            verts = tuple(float(x) for x in m.mesh_vert[v0 : v0 + nv].ravel())
            faces = tuple(int(x) for x in m.mesh_face[f0 : f0 + nf].ravel())
        out.append(
            Geom(
                t,
                tuple(float(x) for x in m.geom_size[g]),
                tuple(float(x) for x in m.geom_pos[g]),
                tuple(float(x) for x in m.geom_quat[g]),
                tuple(float(x) for x in rgba),
                verts,
                faces,
            )
        )
    return tuple(out)
