"""A stage NLP evaluated with numpy arrays and scipy matrices by its stage kernels, without
building the NLP's CasADi graph (at N = 100 000 that graph takes seconds to build; these
evaluations take milliseconds)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from spacetime.nlp.kernels import mapped

CHUNK = 1024  # stages per mapped call of a numeric evaluation (a map's set-up grows with its size)


class Batch:
    """A stage kernel evaluated over n stages with numpy arrays, in chunks of CHUNK stages, through
    CasADi's zero-copy buffers: inputs (n, d) and outputs (n, d) C-ordered, i.e. column-major (d, n)."""

    def __init__(self, fn: ca.Function, n: int, split: bool = False):
        self.n = n
        self.sizes = [fn.nnz_out(i) for i in range(fn.n_out())]
        c = min(n, CHUNK)
        self.parts = []
        for start, size in [(s, c) for s in range(0, n - n % c, c)] + ([(n - n % c, n % c)] if n % c else []):
            if not self.parts or self.parts[-1][2] != size:
                buf, trig = mapped(fn, size, split).buffer()
            self.parts.append((start, start + size, size, buf, trig))

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        outs = [np.empty((self.n, d)) for d in self.sizes]
        for a, b, _, buf, trig in self.parts:
            views = [np.ascontiguousarray(x[a:b]) for x in args]  # kept alive until trig() returns
            res = [o[a:b] for o in outs]
            for i, v in enumerate(views):
                buf.set_arg(i, memoryview(v.reshape(-1)))
            for i, o in enumerate(res):
                buf.set_res(i, memoryview(o.reshape(-1)))
            trig()
        return outs


class NumericNLP:
    """A StageNLP's values and exact derivatives as numpy vectors and scipy CSC matrices, evaluated
    by its stage kernels without building the NLP's CasADi graph (at N = 100 000 that graph takes
    seconds to build; these evaluations take milliseconds)."""

    def __init__(self, nlp):
        self.nlp = nlp
        self.nw, self.ng = nlp.nw, nlp.ng
        self.groups = []
        names = []
        for kg in nlp.groups:
            n, m, pl = kg.n, kg.m, kg.places
            contiguous = np.array_equal(kg.partner, kg.stages + 1) and (n == 1 or bool(np.all(np.diff(kg.stages) == 1)))
            grp = dict(
                group=kg,
                n=n,
                m=m,
                first=int(kg.stages[0]),
                contiguous=contiguous,
                params=np.ascontiguousarray(kg.params.T),
                lam_index=np.ascontiguousarray(kg.rows.T),
                kernels={"values": kg.values, "jac": kg.jac, "grad": kg.grad, "hess": kg.hess},
                has={
                    "values": True,
                    "jac": bool(m and pl["j_rows"].size),
                    "grad": bool(kg.objs and pl["g_idx"].size),
                    "hess": bool(pl["h_rows"].size),
                },
                names=[b.name for b in kg.objs],
            )
            self.groups.append(grp)
            names += grp["names"]
        self.names = list(dict.fromkeys(names))
        self._jac_sp = self._hess_sp = self._jac_rc = None

    def _eval(self, grp, which: str, *args):
        """A group's kernel over its stages; the batch (its maps) is made on first use."""
        key = "_batch_" + which
        if key not in grp:
            grp[key] = Batch(grp["kernels"][which], grp["n"], split=which in ("jac", "hess"))
        return grp[key](*args)

    def _jac_triplets(self):
        """(rows, cols) of the Jacobian's entries in the kernels' order (int32)."""
        if self._jac_rc is None:
            pls = [g["group"].places for g in self.groups if g["has"]["jac"]]
            rows = np.concatenate([p["j_rows"][p["j_keep"]] for p in pls]) if pls else np.zeros(0, np.int64)
            cols = np.concatenate([p["j_cols"][p["j_keep"]] for p in pls]) if pls else np.zeros(0, np.int64)
            self._jac_rc = (rows.astype(np.int32), cols.astype(np.int32))
        return self._jac_rc

    def _jac_structure(self):
        # the Jacobian's CSC structure: its entries are unique (a row belongs to one block at one stage)
        if self._jac_sp is None:
            rows, cols = self._jac_triplets()
            order = np.lexsort((rows, cols))
            indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=self.nw))]).astype(np.int32)
            self._jac_sp = (order, rows[order], indptr)
        return self._jac_sp

    def _jac_values(self, w) -> np.ndarray:
        W = self._stages(w)
        vals = []
        for grp in self.groups:
            if grp["has"]["jac"]:
                zk, zn = self._args(W, grp)
                keep = grp["group"].places["j_keep"]
                vals.append(self._eval(grp, "jac", zk, zn, grp["params"])[0].ravel()[keep])
        return np.concatenate(vals) if vals else np.zeros(0)

    def _hess_structure(self):
        # the Hessian's upper triangle: entries at the same place are summed
        if self._hess_sp is None:
            nw = self.nw
            pls = [g["group"].places for g in self.groups if g["has"]["hess"]]
            rows = np.concatenate([p["h_rows"][p["h_keep"]] for p in pls]) if pls else np.zeros(0, np.int64)
            cols = np.concatenate([p["h_cols"][p["h_keep"]] for p in pls]) if pls else np.zeros(0, np.int64)
            uniq, inverse = np.unique(cols * nw + rows, return_inverse=True)
            indptr = np.concatenate([[0], np.cumsum(np.bincount(uniq // nw, minlength=nw))]).astype(np.int32)
            self._hess_sp = (inverse.ravel(), uniq.size, (uniq % nw).astype(np.int32), indptr)
        return self._hess_sp

    def _stages(self, w) -> np.ndarray:
        nlp = self.nlp
        W = np.zeros(nlp.S * nlp.nz)
        W[: nlp.nw] = np.asarray(w, dtype=float).ravel()
        return W.reshape(nlp.S, nlp.nz)

    def _args(self, W, grp):
        if grp["contiguous"]:
            a = grp["first"]
            return W[a : a + grp["n"]], W[a + 1 : a + 1 + grp["n"]]
        return W[grp["group"].stages], W[grp["group"].partner]

    def fg(self, w) -> tuple[float, np.ndarray, dict]:
        """Objective, constraint vector (ng,) and the objective by term name."""
        W = self._stages(w)
        g = np.zeros(self.ng)
        by_name = dict.fromkeys(self.names, 0.0)
        for grp in self.groups:
            zk, zn = self._args(W, grp)
            r, terms = self._eval(grp, "values", zk, zn, grp["params"])
            if grp["m"]:
                g[grp["lam_index"]] = r
            for j, name in enumerate(grp["names"]):
                by_name[name] += float(terms[:, j].sum())
        return float(sum(by_name.values())), g, by_name

    def grad(self, w) -> np.ndarray:
        W = self._stages(w)
        vals, idx = [], []
        for grp in self.groups:
            if grp["has"]["grad"]:
                zk, zn = self._args(W, grp)
                pl = grp["group"].places
                vals.append(self._eval(grp, "grad", zk, zn, grp["params"])[0].ravel()[pl["g_keep"]])
                idx.append(pl["g_idx"][pl["g_keep"]])
        if not vals:
            return np.zeros(self.nw)
        return np.bincount(np.concatenate(idx), weights=np.concatenate(vals), minlength=self.nw)

    def jac(self, w):
        """The constraint Jacobian (ng, nw) as a scipy CSC matrix."""
        order, indices, indptr = self._jac_structure()
        return _csc(self._jac_values(w)[order], indices, indptr, (self.ng, self.nw))

    def jac_coo(self, w):
        """The constraint Jacobian as a scipy COO matrix, entries in the kernels' order (no sorting:
        for products and for assembling larger matrices; at N = 100 000 sorting costs 0.25 s)."""
        import scipy.sparse as sps

        return sps.coo_matrix((self._jac_values(w), self._jac_triplets()), shape=(self.ng, self.nw))

    def hess_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of ``hess``'s entries, in its data's order (column by column): the pattern
        without an evaluation."""
        _, _, indices, indptr = self._hess_structure()
        return indices, np.repeat(np.arange(self.nw, dtype=np.int32), np.diff(indptr))

    def hess(self, w, sigma: float, lam) -> object:
        """The upper triangle of the Lagrangian's Hessian σ ∇²f + Σ λ_i ∇²g_i, scipy CSC (nw, nw)."""
        W = self._stages(w)
        lam = np.asarray(lam, dtype=float).ravel()
        inverse, nnz, indices, indptr = self._hess_structure()
        vals = []
        for grp in self.groups:
            if grp["has"]["hess"]:
                zk, zn = self._args(W, grp)
                lb = lam[grp["lam_index"]] if grp["m"] else np.zeros((grp["n"], 0))
                sg = np.full((grp["n"], 1), float(sigma))
                keep = grp["group"].places["h_keep"]
                vals.append(self._eval(grp, "hess", zk, zn, grp["params"], lb, sg)[0].ravel()[keep])
        data = np.bincount(inverse, weights=np.concatenate(vals), minlength=nnz) if vals else np.zeros(0)
        return _csc(data, indices, indptr, (self.nw, self.nw))


def upper_times(Hu, x: np.ndarray) -> np.ndarray:
    """H x for the symmetric H whose upper triangle is Hu (``hess``'s matrix)."""
    return Hu @ x + Hu.T @ x - Hu.diagonal() * x


def _csc(data, indices, indptr, shape):
    import scipy.sparse as sps  # here: values alone (residuals, every solve's summary) need no scipy

    return sps.csc_matrix((data, indices, indptr), shape=shape)
