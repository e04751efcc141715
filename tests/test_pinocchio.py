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
