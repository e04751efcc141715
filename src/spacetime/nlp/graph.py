"""The CasADi graph of a whole stage NLP (what IPOPT, FATROP and sqpmethod take): every group's
kernels mapped over its stages, their outputs placed by index arithmetic into f, g, ∇f, the
Jacobian and the Hessian, without asking CasADi to differentiate the large mapped graph."""

from __future__ import annotations

import casadi as ca
import numpy as np

from spacetime.nlp.kernels import mapped


def _drop(vals, idx, n, other=None):
    """Keep the entries of each (MX values, indices[, other indices]) triple with index < n."""
    out_v, out_i, out_o = [], [], []
    for k, (v, i) in enumerate(zip(vals, idx)):
        keep = i < n
        if keep.all():
            out_v.append(v)
            out_i.append(i)
            if other is not None:
                out_o.append(other[k])
        elif keep.any():
            sel = np.flatnonzero(keep)
            out_v.append(v[sel.tolist()])
            out_i.append(i[sel])
            if other is not None:
                out_o.append(other[k][sel])
    return (out_v, out_i) if other is None else (out_v, out_i, out_o)


def ccs(nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray):
    """Compressed-column sparsity from unique (row, col) pairs; returns (Sparsity, position of
    each pair in the nonzero vector)."""
    # lists, not numpy arrays: CasADi's typemap walks numpy arrays element by element
    sp, pos = ca.Sparsity.triplet(nrow, ncol, rows.tolist(), cols.tolist(), True)
    return sp, np.asarray(pos, dtype=np.int64)


def summed(nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray):
    """Sparsity of the sum of entries at (possibly repeated) (row, col) pairs, and a 0/1 matrix
    A with nonzeros(sum) = A @ entries."""
    key = cols.astype(np.int64) * nrow + rows
    uniq, inverse = np.unique(key, return_inverse=True)
    sp, _ = ccs(nrow, ncol, (uniq % nrow).astype(np.int64), (uniq // nrow).astype(np.int64))
    # np.unique sorts by key = col * nrow + row, which is exactly CCS order
    a = ca.DM(
        ca.Sparsity.triplet(uniq.size, key.size, inverse.tolist(), list(range(key.size))),
        1.0,
    )
    return sp, a


def stage_arguments(nlp, Z, s: np.ndarray, partner: np.ndarray):
    """MX arguments (z_k, z_{partner(k)}) of a mapped call over the stages s."""
    n = s.size
    if not np.array_equal(partner, s + 1):
        return ca.horzcat(*[Z[:, int(i)] for i in s]), ca.horzcat(*[Z[:, int(i)] for i in partner])
    if n == nlp.S - 1 and np.array_equal(s, np.arange(n)):
        return Z[:, 0 : nlp.S - 1], Z[:, 1 : nlp.S]
    if n > 1 and np.all(np.diff(s) == 1):
        return Z[:, int(s[0]) : int(s[-1]) + 1], Z[:, int(s[0]) + 1 : int(s[-1]) + 2]
    return ca.horzcat(*[Z[:, int(i)] for i in s]), ca.horzcat(*[Z[:, int(i) + 1] for i in s])


class _Pieces:
    """Every group's mapped outputs with their global places, gathered before assembly."""

    def __init__(self):
        self.f_terms, self.f_by_name = [], {}
        self.grad_vals, self.grad_idx = [], []
        self.g_vals, self.g_rows = [], []
        self.j_vals, self.j_rows, self.j_cols = [], [], []
        self.h_vals, self.h_rows, self.h_cols = [], [], []

    def add(self, grp, zk, zn, lam_g, lam_f) -> None:
        n, m, pl, rows = grp.n, grp.m, grp.places, grp.rows
        Pv = ca.DM(grp.params) if grp.params.size else ca.DM(0, n)
        rv, tv = mapped(grp.values, n)(zk, zn, Pv)
        if grp.objs:
            sums = ca.sum2(tv)
            self.f_terms.append(ca.sum1(sums))
            for j, b in enumerate(grp.objs):
                self.f_by_name[b.name] = self.f_by_name.get(b.name, 0) + sums[j]
            if pl["g_idx"].size:
                self.grad_vals.append(ca.vec(mapped(grp.grad, n)(zk, zn, Pv)))
                self.grad_idx.append(pl["g_idx"])
        if m:
            self.g_vals.append(ca.vec(rv))
            self.g_rows.append(rows.ravel(order="F"))
            if pl["j_rows"].size:
                self.j_vals.append(ca.vec(mapped(grp.jac, n, split=True)(zk, zn, Pv)))
                self.j_rows.append(pl["j_rows"])
                self.j_cols.append(pl["j_cols"])
        if pl["h_rows"].size:
            lam_b = ca.reshape(lam_g[rows.ravel(order="F").tolist()], m, n) if m else ca.MX(0, n)
            hv = mapped(grp.hess, n, split=True)(zk, zn, Pv, lam_b, ca.repmat(lam_f, 1, n))
            self.h_vals.append(ca.vec(hv))
            self.h_rows.append(pl["h_rows"])
            self.h_cols.append(pl["h_cols"])


def build_graph(nlp) -> dict:
    """The NLP's MX graph and functions: w, f, g, f_by_name, fg_fn, terms_fn, grad_f_fn, jac_g_fn,
    jac_fg_fn, hess_triu_fn, hess_full_fn, jacobian_sparsity."""
    nz, S = nlp.nz, nlp.S
    w = ca.MX.sym("w", nlp.nw)
    body = ca.reshape(w[: nz * (S - 1)], nz, S - 1)
    last = w[nz * (S - 1) :]
    if nlp.nterm < nz:
        last = ca.vertcat(last, ca.MX.zeros(nz - nlp.nterm, 1))
    Z = ca.horzcat(body, last)
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", nlp.ng)
    pieces = _Pieces()
    for grp in nlp.groups:
        zk, zn = stage_arguments(nlp, Z, grp.stages, grp.partner)
        pieces.add(grp, zk, zn, lam_g, lam_f)
    return _assemble(nlp, pieces, w, lam_f, lam_g)


def _assemble(nlp, pc: _Pieces, w, lam_f, lam_g) -> dict:
    nw, ng = nlp.nw, nlp.ng
    p = ca.MX.sym("p", 0)
    # entries on the last stage's padding are derivatives with respect to constants: drop them
    grad_vals, grad_idx = _drop(pc.grad_vals, pc.grad_idx, nw)
    j_vals, j_cols, j_rows = _drop(pc.j_vals, pc.j_cols, nw, pc.j_rows)
    h_vals, h_cols, h_rows = _drop(pc.h_vals, pc.h_cols, nw, pc.h_rows)  # triu: row ≤ col
    f = ca.sum1(ca.vertcat(*pc.f_terms)) if pc.f_terms else ca.MX(0)
    g = ca.MX(0, 1)
    if pc.g_vals:
        perm = np.empty(ng, dtype=np.int64)
        perm[np.concatenate(pc.g_rows)] = np.arange(ng)
        g = ca.vertcat(*pc.g_vals)[perm.tolist()]
    grad = ca.MX(nw, 1)
    if grad_vals:
        idx = np.concatenate(grad_idx)
        gsp, A = summed(nw, 1, idx, np.zeros_like(idx))
        grad = ca.densify(ca.sparsity_cast(ca.mtimes(A, ca.vertcat(*grad_vals)), gsp))
    jac_g = ca.MX(ng, nw)
    if j_vals:
        jsp_all, pos = ccs(ng, nw, np.concatenate(j_rows), np.concatenate(j_cols))
        inv = np.empty_like(pos)
        inv[pos] = np.arange(pos.size)
        jac_g = ca.sparsity_cast(ca.vertcat(*j_vals)[inv.tolist()], jsp_all)
    hess = ca.MX(nw, nw)
    if h_vals:
        hsp_all, A = summed(nw, nw, np.concatenate(h_rows), np.concatenate(h_cols))
        hess = ca.sparsity_cast(ca.mtimes(A, ca.vertcat(*h_vals)), hsp_all)
    f_by_name = pc.f_by_name
    full = hess + ca.tril(hess.T, False)
    hess_io = (["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    return {
        "w": w,
        "f": f,
        "g": g,
        "f_by_name": f_by_name,
        "fg_fn": ca.Function("nlp_fg", [w], [f, g]),
        "terms_fn": ca.Function("nlp_terms", [w], [ca.vertcat(*f_by_name.values()) if f_by_name else ca.MX(0, 1)]),
        "grad_f_fn": ca.Function("nlp_grad_f", [w, p], [f, grad], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g_fn": ca.Function("nlp_jac_g", [w, p], [g, jac_g], ["x", "p"], ["g", "jac_g_x"]),
        "jac_fg_fn": ca.Function(
            "nlp_jac_fg", [w, p], [f, grad, g, jac_g], ["x", "p"], ["f", "grad_f_x", "g", "jac_g_x"]
        ),
        "hess_triu_fn": ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [hess], *hess_io),
        "hess_full_fn": ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [full], *hess_io),
        "jacobian_sparsity": jac_g.sparsity(),
    }


GRAPH_NAMES = frozenset(
    ("w", "f", "g", "f_by_name", "fg_fn", "terms_fn", "grad_f_fn", "jac_g_fn", "jac_fg_fn", "hess_triu_fn")
    + ("hess_full_fn", "jacobian_sparsity")
)
