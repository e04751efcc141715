"""A second referee: Pinocchio's rnea and crba on our exported MJCF."""

import casadi as ca
import numpy as np
import pytest

import spacetime as st
from spacetime.dynamics.tree import inverse_dynamics_tree
from spacetime.model import to_mjcf

pin = pytest.importorskip("pinocchio")


def _trees():
    from test_tree_dynamics import _mixed_tree

    return {
        "arm3": st.characters.arm3(),
        "luxo": st.characters.luxo(),
        "biped5": st.characters.biped5(),
        "mixed": _mixed_tree(),
    }


@pytest.mark.parametrize("name", ["arm3", "luxo", "biped5", "mixed"])
def test_rnea_and_crba_equal_pinocchio(tmp_path, name):
    tree = _trees()[name]
    path = tmp_path / f"{name}.xml"
    path.write_text(to_mjcf(tree))
    model = pin.buildModelFromMJCF(str(path))
    data = model.createData()
    assert model.nq == tree.nq
    q, qd, qdd = (ca.SX.sym(n, tree.nq) for n in ("q", "qd", "qdd"))
    expr = inverse_dynamics_tree(tree, q, qd, qdd)
    f = ca.Function("id", [q, qd, qdd], [expr, ca.jacobian(expr, qdd)])
    rng = np.random.default_rng(5)
    for _ in range(50):
        x, v, a = (rng.uniform(-2, 2, tree.nq) for _ in range(3))
        tau, M = f(x, v, a)
        np.testing.assert_allclose(np.asarray(tau).ravel(), pin.rnea(model, data, x, v, a), atol=1e-9, rtol=0)
        Mp = pin.crba(model, data, x)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(np.asarray(M), Mp, atol=1e-9, rtol=0)


def test_humanoid_rnea_and_crba_equal_pinocchio(tmp_path):
    # Pinocchio's free flyer stores (x, y, z, qx, qy, qz, qw) and a body-frame linear velocity;
    # MuJoCo's (and ours) (x, y, z, qw, qx, qy, qz) and a world-frame one: convert, then compare
    from spacetime.core.quaternion import matrix as quat_matrix
    from test_tree_dynamics import _random_state

    h = st.characters.humanoid()
    path = tmp_path / "h.xml"
    path.write_text(to_mjcf(h))
    model = pin.buildModelFromMJCF(str(path))
    data = model.createData()
    assert (model.nq, model.nv) == (h.nq, h.nv)
    q, qd, qdd = ca.SX.sym("q", h.nq), ca.SX.sym("qd", h.nv), ca.SX.sym("qdd", h.nv)
    e = inverse_dynamics_tree(h, q, qd, qdd)
    f = ca.Function("id", [q, qd, qdd], [e])
    Mf = ca.Function("M", [q], [ca.jacobian(e, qdd)])
    # where each joint's coordinates sit in both models
    ours_q = {n: i for i, n in enumerate(h.coord_names)}
    ours_v = {n: i for i, n in enumerate(h.dof_names)}
    rng = np.random.default_rng(9)
    for _ in range(50):
        x, v, a = _random_state(h, rng)
        tau = np.asarray(f(x, v, a)).ravel()
        qp, vp, ap = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
        R = quat_matrix(x[3:7])
        tau_p = np.zeros(model.nv)
        T = np.zeros((h.nv, model.nv))  # our velocities = T · Pinocchio's
        for jid in range(1, model.njoints):
            name, jq, jv = model.names[jid], model.joints[jid].idx_q, model.joints[jid].idx_v
            kind = model.joints[jid].shortname()
            if "FreeFlyer" in kind:
                i, k = ours_q[f"{name}_x"], ours_v[f"{name}_vx"]
                w_loc = v[k + 3 : k + 6]
                v_loc = R.T @ v[k : k + 3]
                qp[jq : jq + 7] = [*x[i : i + 3], *x[i + 4 : i + 7], x[i + 3]]
                vp[jv : jv + 6] = [*v_loc, *w_loc]
                ap[jv : jv + 6] = [*(R.T @ a[k : k + 3] - np.cross(w_loc, v_loc)), *a[k + 3 : k + 6]]
                tau_p[jv : jv + 6] = [*(R.T @ tau[k : k + 3]), *tau[k + 3 : k + 6]]
                T[k : k + 3, jv : jv + 3] = R
                T[k + 3 : k + 6, jv + 3 : jv + 6] = np.eye(3)
            elif "Spherical" in kind:
                i, k = ours_q[f"{name}_qw"], ours_v[f"{name}_wx"]
                qp[jq : jq + 4] = [*x[i + 1 : i + 4], x[i]]
                vp[jv : jv + 3], ap[jv : jv + 3], tau_p[jv : jv + 3] = v[k : k + 3], a[k : k + 3], tau[k : k + 3]
                T[k : k + 3, jv : jv + 3] = np.eye(3)
            else:  # hinges, alone or merged by Pinocchio into a composite (a body's two ankle hinges)
                n = model.joints[jid].nq
                i = ours_q[name.removeprefix("Composite_")]
                k = ours_v[name.removeprefix("Composite_")]
                qp[jq : jq + n], vp[jv : jv + n] = x[i : i + n], v[k : k + n]
                ap[jv : jv + n], tau_p[jv : jv + n] = a[k : k + n], tau[k : k + n]
                T[k : k + n, jv : jv + n] = np.eye(n)
        np.testing.assert_allclose(tau_p, pin.rnea(model, data, qp, vp, ap), atol=1e-9, rtol=0)
        Mp = pin.crba(model, data, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(T.T @ np.asarray(Mf(x)) @ T, Mp, atol=1e-9, rtol=0)
