"""A stage-structured NLP with exact sparse derivatives assembled block by block.

The decision vector is a matrix Z of shape (nz, S) stored column by column: column k holds
the variables of stage k. Every constraint and objective term is a *block*: one small CasADi SX
function ``fn(z_k, z_{k+1}, p) -> r`` applied at a list of stages. Blocks are evaluated with
``Function.map`` (constant symbolic size whatever the number of stages), and so are their
Jacobians and Hessians; the global sparse patterns are put together with numpy index arithmetic
instead of asking CasADi to differentiate the large mapped graph (which costs seconds at
N = 100 000). The result is exact: every nonzero comes from the stage function's own derivative.

Layout of the constraint vector: rows are sorted by stage, then by the order in which blocks were
added, then by row within a block. So the Jacobian is banded: a row of stage k touches only
columns of stages k and k + 1.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass
class Block:
    """One kind of stage function and the stages where it applies."""

    name: str
    fn: ca.Function  # (z_k, z_{k+1}, p) -> (m, 1); objective blocks have m = 1
    stages: np.ndarray  # (n,) stage indices, each < S - 1
    params: np.ndarray  # (np, n)
    lower: np.ndarray | None = None  # (m, n) for constraints
    upper: np.ndarray | None = None
    objective: bool = False
    # the stage whose variables are the function's second argument (default: k + 1, the chain
    # neighbour); another stage links the ends of a motion, e.g. a periodic gait's last and first
    partner: np.ndarray | None = None
    # filled by StageNLP
    rows: np.ndarray | None = field(default=None, repr=False)  # (m, n) global row indices


THREADED_FROM = 20_000  # instructions of one stage's kernel


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _instructions(fn: ca.Function) -> int:
    try:
        return fn.n_instructions()
    except RuntimeError:  # a compiled kernel (an external function) has no instruction list
        return 0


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


def _bounds(value, m: int, n: int) -> np.ndarray:
    """Bounds given as a scalar, an (m,) vector (the same at every stage) or an (m, n) array."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    return np.broadcast_to(a, (m, n)).copy()


def _uses(expr: ca.SX, names: set) -> bool:
    """Whether the expression involves any of the named symbols (its free symbols, read off the
    graph: ca.depends_on builds a Jacobian's sparsity, 0.23 s of the humanoid's build)."""
    return any(v.name() in names for v in ca.symvar(expr))


def _nonzeros(x: ca.SX) -> ca.SX:
    return ca.vertcat(*x.nonzeros()) if x.nnz() else ca.SX(0, 1)


def _ccs(nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray):
    """Compressed-column sparsity from unique (row, col) pairs; returns (Sparsity, position of
    each pair in the nonzero vector)."""
    # lists, not numpy arrays: CasADi's typemap walks numpy arrays element by element
    sp, pos = ca.Sparsity.triplet(nrow, ncol, rows.tolist(), cols.tolist(), True)
    return sp, np.asarray(pos, dtype=np.int64)


def _summed(nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray):
    """Sparsity of the sum of entries at (possibly repeated) (row, col) pairs, and a 0/1 matrix
    A with nonzeros(sum) = A @ entries."""
    key = cols.astype(np.int64) * nrow + rows
    uniq, inverse = np.unique(key, return_inverse=True)
    sp, _ = _ccs(nrow, ncol, (uniq % nrow).astype(np.int64), (uniq // nrow).astype(np.int64))
    # np.unique sorts by key = col * nrow + row, which is exactly CCS order
    a = ca.DM(
        ca.Sparsity.triplet(uniq.size, key.size, inverse.tolist(), list(range(key.size))),
        1.0,
    )
    return sp, a


def _needed(j: int, env: dict) -> bool:
    """Whether a group's derivative kernel j (1 Jacobian, 2 gradient, 3 Hessian) is evaluated."""
    return bool(env["m"]) if j == 1 else bool(env["objs"]) if j == 2 else True


class StageNLP:
    """An NLP made of stage blocks; see the module docstring for the layout."""

    def __init__(self, nz: int, stages: int, terminal: int | None = None, compile_kernels=None):
        """``compile_kernels``: None, or a callable turning a stage kernel into a compiled one
        (``spacetime.nlp.compiled.Compiler``), applied to the derivative kernels."""
        self.compile_kernels = compile_kernels
        self.nz = nz
        self.S = stages
        self.nterm = nz if terminal is None else terminal  # variables of the last stage
        self.blocks: list[Block] = []
        self.lbx = np.full((nz, stages), -np.inf)
        self.ubx = np.full((nz, stages), np.inf)
        self._built = False

    @property
    def nw(self) -> int:
        return self.nz * (self.S - 1) + self.nterm

    def flat(self, Z: np.ndarray) -> np.ndarray:
        """Decision vector (nw,) from a stage matrix (nz, S) (the last stage's padding dropped)."""
        return np.asarray(Z, dtype=float).T.ravel()[: self.nw]

    def unflat(self, w) -> np.ndarray:
        """Stage matrix (nz, S) from a decision vector, the last stage padded with zeros."""
        full = np.zeros(self.nz * self.S)
        full[: self.nw] = np.asarray(w, dtype=float).ravel()
        return full.reshape(self.S, self.nz).T

    def add(self, block: Block) -> Block:
        block.stages = np.asarray(block.stages, dtype=np.int64)
        if block.partner is None:
            if block.stages.size and block.stages.max() >= self.S - 1:
                raise ValueError(f"block {block.name}: stage index beyond the last stage with a successor")
            block.partner = block.stages + 1
        else:
            block.partner = np.asarray(block.partner, dtype=np.int64)
            if block.partner.shape != block.stages.shape or (block.partner.size and block.partner.max() >= self.S):
                raise ValueError(f"block {block.name}: partner stages must match the stages and exist")
        n = block.stages.size
        block.params = np.asarray(block.params, dtype=float).reshape(-1, n) if n else np.zeros((0, 0))
        if not block.objective:
            m = block.fn.size1_out(0)
            block.lower = _bounds(block.lower, m, n)
            block.upper = _bounds(block.upper, m, n)
        self.blocks.append(block)
        self._built = False
        return block

    # ------------------------------------------------------------------ layout
    def _layout(self):
        cons = [b for b in self.blocks if not b.objective and b.stages.size]
        keys, owners = [], []
        for bi, b in enumerate(cons):
            m = b.fn.size1_out(0)
            n = b.stages.size
            stage = np.broadcast_to(b.stages[None, :], (m, n))
            keys.append(np.stack([stage.ravel(order="F"), np.full(m * n, bi), np.tile(np.arange(m), n)], axis=0))
            owners.append((b, m, n))
        if keys:
            allk = np.concatenate(keys, axis=1)
            order = np.lexsort((allk[2], allk[1], allk[0]))
            rank = np.empty_like(order)
            rank[order] = np.arange(order.size)
        else:
            rank = np.zeros(0, dtype=np.int64)
        off = 0
        for b, m, n in owners:
            b.rows = rank[off : off + m * n].reshape((m, n), order="F")
            off += m * n
        self.ng = off
        self.cons = cons
        self.objs = [b for b in self.blocks if b.objective and b.stages.size]
        self.lbg = np.zeros(self.ng)
        self.ubg = np.zeros(self.ng)
        for b in cons:
            self.lbg[b.rows.ravel(order="F")] = b.lower.ravel(order="F")
            self.ubg[b.rows.ravel(order="F")] = b.upper.ravel(order="F")

    def row_stage(self) -> np.ndarray:
        """(ng,) the stage that owns each constraint row."""
        out = np.zeros(self.ng, dtype=np.int64)
        for b in self.cons:
            out[b.rows] = b.stages[None, :]
        return out

    def stage_path_rows(self, skip: str = "gap") -> list[int]:
        """Number of constraint rows of each stage that are not chain links (for FATROP)."""
        counts = np.zeros(self.S, dtype=np.int64)
        for b in self.cons:
            if b.name != skip:
                np.add.at(counts, b.stages, b.fn.size1_out(0))
        return counts.tolist()

    def _args(self, Z, s: np.ndarray, partner: np.ndarray):
        """MX arguments (z_k, z_{partner(k)}) of a mapped call over the stages s."""
        n = s.size
        if not np.array_equal(partner, s + 1):
            return ca.horzcat(*[Z[:, int(i)] for i in s]), ca.horzcat(*[Z[:, int(i)] for i in partner])
        if n == self.S - 1 and np.array_equal(s, np.arange(n)):
            zk, zn = Z[:, 0 : self.S - 1], Z[:, 1 : self.S]
        elif n > 1 and np.all(np.diff(s) == 1):
            zk, zn = Z[:, int(s[0]) : int(s[-1]) + 1], Z[:, int(s[0]) + 1 : int(s[-1]) + 2]
        else:
            zk = ca.horzcat(*[Z[:, int(i)] for i in s])
            zn = ca.horzcat(*[Z[:, int(i) + 1] for i in s])
        return zk, zn

    @staticmethod
    def _mapped(fn: ca.Function, n: int, split: bool = False) -> ca.Function:
        """fn over n stages. ``split``: a kernel heavy enough (THREADED_FROM instructions a stage) is
        evaluated by all cores, the stages shared out (measured on the humanoid's jump, 60
        stages: Hessian 126 → 77 ms, Jacobian 29 → 24 ms on 2 cores; on luxo's small kernels
        the threads' start-up costs more than they save: 2.5 → 3.2 ms)."""
        if n == 1:
            return fn
        if split and _cores() > 1 and _instructions(fn) >= THREADED_FROM:
            return fn.map(n, "thread", _cores())
        return fn.map(fn.name() + "_map", "serial", n, [], [])

    def build(self):
        """Create the stage kernels and the index arithmetic that places their values in the global
        vectors and matrices. The CasADi graph of the whole NLP (``fg_fn``, ``jac_g_fn``, … for
        IPOPT, FATROP and sqpmethod) is made on first use; ``numeric`` evaluates without it."""
        self._layout()
        nz = self.nz
        zs = ca.SX.sym("zk", nz)
        zn = ca.SX.sym("zn", nz)
        zz = ca.vertcat(zs, zn)
        zn_names = {zn[i].name() for i in range(nz)}
        zz_names = zn_names | {zs[i].name() for i in range(nz)}

        self.linear_constraints = True
        self.constant_hessian = True
        self.coupling: set[str] = set()
        # blocks that act on the same stages share their kernels: a few maps per group instead
        # of several per block (creating a map over 100 000 stages costs about 0.1 s)
        groups: dict[tuple, list[Block]] = {}
        for b in self.objs + self.cons:
            groups.setdefault((tuple(b.stages.tolist()), tuple(b.partner.tolist())), []).append(b)
        kernels = []  # per group: its SX kernels and what assembling them needs
        for gi, blocks in enumerate(groups.values()):
            stages, partner = blocks[0].stages, blocks[0].partner
            n = stages.size
            cons = [b for b in blocks if not b.objective]
            objs = [b for b in blocks if b.objective]
            pks = [ca.SX.sym(f"p{j}", b.params.shape[0]) for j, b in enumerate(blocks)]
            out = {id(b): b.fn(zs, zn, pk) for b, pk in zip(blocks, pks)}
            for b in cons:  # constraints other than the chain's links that tie two stages together
                if b.name != "gap" and (not np.array_equal(b.partner, b.stages + 1) or _uses(out[id(b)], zn_names)):
                    self.coupling.add(b.name.split("@")[0])
            r = ca.vertcat(*[out[id(b)] for b in cons]) if cons else ca.SX(0, 1)
            terms = ca.vertcat(*[out[id(b)] for b in objs]) if objs else ca.SX(0, 1)
            # one node per distinct subexpression before differentiating (the kinematics of a
            # tree repeat; measured on the humanoid: its Hessian kernels 11 % fewer instructions)
            r, terms = ca.cse(r), ca.cse(terms)
            m = r.shape[0]
            jac = ca.jacobian(r, zz)
            grad = ca.jacobian(ca.sum1(terms), zz) if objs else ca.SX(1, 2 * nz)
            lam = ca.SX.sym("lam", m)
            sigma = ca.SX.sym("sigma")
            lagr = (sigma * ca.sum1(terms) if objs else 0) + (ca.dot(lam, r) if m else 0)
            hess = ca.triu(ca.hessian(lagr, zz)[0]) if (m or objs) else ca.SX(2 * nz, 2 * nz)
            if hess.nnz() and _uses(hess, zz_names):
                self.constant_hessian = False
            if jac.nnz() and _uses(jac, zz_names):
                self.linear_constraints = False
            P = ca.vertcat(*pks)
            # values, Jacobian and gradient in separate kernels: a mapped call evaluates all of its
            # outputs, and IPOPT asks for f and g about twice as often as for their derivatives
            k0 = ca.Function(f"group{gi}", [zs, zn, P], [r, terms])
            k1 = ca.Function(f"group{gi}_jac", [zs, zn, P], [_nonzeros(jac)])
            kg = ca.Function(f"group{gi}_grad", [zs, zn, P], [_nonzeros(grad)])
            k2 = ca.Function(f"group{gi}_hess", [zs, zn, P, lam, sigma], [_nonzeros(hess)])
            rows = np.vstack([b.rows for b in cons]) if cons else np.zeros((0, n), dtype=np.int64)
            env = dict(blocks=blocks, stages=stages, partner=partner, n=n, cons=cons, objs=objs, m=m, rows=rows)
            env["params"] = np.vstack([b.params for b in blocks]) if P.numel() else np.zeros((0, n))
            env["places"] = self._places(stages, partner, jac.sparsity(), grad.sparsity(), hess.sparsity(), rows)
            kernels.append([k0, k1, kg, k2, env])
        if self.compile_kernels is not None:  # all at once: the compiler runs them in parallel
            todo = [(i, j) for i, kk in enumerate(kernels) for j in (1, 2, 3) if _needed(j, kk[4])]
            done = self.compile_kernels.many([kernels[i][j] for i, j in todo])
            for (i, j), fn in zip(todo, done):
                kernels[i][j] = fn
        self._kernels = kernels
        self._numeric = None
        self._built = True
        return self

    def _places(self, stages, partner, jsp, gsp, hsp, rows) -> dict:
        """Global positions of a group's kernel outputs, stage-major (the order of a mapped
        output's nonzeros): Jacobian (row, col), gradient index, Hessian (row ≤ col); entries on
        the last stage's padding (derivatives with respect to constants) are marked ``keep`` False."""
        nz, nw = self.nz, self.nw
        base = (stages * nz)[None, :]
        pbase = (partner * nz)[None, :] - nz  # a local index nz + i is entry i of the partner

        def place(local):
            local = np.asarray(local, np.int64)
            return np.where(local[:, None] < nz, local[:, None] + base, local[:, None] + pbase)

        out = {}
        jr, jc = (np.asarray(a, np.int64) for a in jsp.get_triplet())
        out["j_rows"] = rows[jr, :].ravel(order="F")
        out["j_cols"] = place(jc).ravel(order="F")
        _, gc = (np.asarray(a, np.int64) for a in gsp.get_triplet())
        out["g_idx"] = place(gc).ravel(order="F")
        hr, hc = (np.asarray(a, np.int64) for a in hsp.get_triplet())
        gr_, gc_ = place(hr), place(hc)  # a partner before its stage lands below the diagonal
        out["h_local"] = (hr, hc)  # in the (z_k, z_partner) block of one stage
        out["h_rows"] = np.minimum(gr_, gc_).ravel(order="F")
        out["h_cols"] = np.maximum(gr_, gc_).ravel(order="F")
        out["j_keep"] = out["j_cols"] < nw
        out["g_keep"] = out["g_idx"] < nw
        out["h_keep"] = out["h_cols"] < nw  # triu: row ≤ col
        return out

    # ------------------------------------------------------------------ the CasADi graph
    def __getattr__(self, name):
        # fg_fn, jac_g_fn, …: the graph of the whole NLP, made once, when a solver first needs it
        if name in _MX_NAMES and self.__dict__.get("_built"):
            self._build_mx()
            return self.__dict__[name]
        raise AttributeError(name)

    def _build_mx(self):
        nz, S = self.nz, self.S
        w = ca.MX.sym("w", self.nw)
        body = ca.reshape(w[: nz * (S - 1)], nz, S - 1)
        last = w[nz * (S - 1) :]
        if self.nterm < nz:
            last = ca.vertcat(last, ca.MX.zeros(nz - self.nterm, 1))
        Z = ca.horzcat(body, last)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", self.ng)
        p = ca.MX.sym("p", 0)

        f_terms, f_by_name = [], {}
        grad_vals, grad_idx = [], []
        g_vals, g_rows = [], []
        j_vals, j_rows, j_cols = [], [], []
        h_vals, h_rows, h_cols = [], [], []
        for k0, k1, kg, k2, env in self._kernels:
            stages, partner, n = env["stages"], env["partner"], env["n"]
            objs, m, rows, pl = env["objs"], env["m"], env["rows"], env["places"]
            zk_, zn_ = self._args(Z, stages, partner)
            Pv = ca.DM(env["params"]) if env["params"].size else ca.DM(0, n)
            lam_b = ca.reshape(lam_g[rows.ravel(order="F").tolist()], m, n) if m else ca.MX(0, n)
            rv, tv = self._mapped(k0, n)(zk_, zn_, Pv)
            if objs:
                sums = ca.sum2(tv)
                f_terms.append(ca.sum1(sums))
                for j, b in enumerate(objs):
                    f_by_name[b.name] = f_by_name.get(b.name, 0) + sums[j]
                if pl["g_idx"].size:
                    grad_vals.append(ca.vec(self._mapped(kg, n)(zk_, zn_, Pv)))
                    grad_idx.append(pl["g_idx"])
            if m:
                g_vals.append(ca.vec(rv))
                g_rows.append(rows.ravel(order="F"))
                if pl["j_rows"].size:
                    j_vals.append(ca.vec(self._mapped(k1, n, split=True)(zk_, zn_, Pv)))
                    j_rows.append(pl["j_rows"])
                    j_cols.append(pl["j_cols"])
            if pl["h_rows"].size:
                hv = self._mapped(k2, n, split=True)(zk_, zn_, Pv, lam_b, ca.repmat(lam_f, 1, n))
                h_vals.append(ca.vec(hv))
                h_rows.append(pl["h_rows"])
                h_cols.append(pl["h_cols"])

        nw, ng = self.nw, self.ng
        # entries on the last stage's padding are derivatives with respect to constants: drop them
        grad_vals, grad_idx = _drop(grad_vals, grad_idx, nw)
        j_vals, j_cols, j_rows = _drop(j_vals, j_cols, nw, j_rows)
        h_vals, h_cols, h_rows = _drop(h_vals, h_cols, nw, h_rows)  # triu: row ≤ col
        f = ca.sum1(ca.vertcat(*f_terms)) if f_terms else ca.MX(0)
        if g_vals:
            allg = ca.vertcat(*g_vals)
            perm = np.empty(ng, dtype=np.int64)
            perm[np.concatenate(g_rows)] = np.arange(ng)
            g = allg[perm.tolist()]
        else:
            g = ca.MX(0, 1)
        if grad_vals:
            idx = np.concatenate(grad_idx)
            _, A = _summed(nw, 1, idx, np.zeros_like(idx))
            gsp, _ = _summed(nw, 1, idx, np.zeros_like(idx))
            grad = ca.densify(ca.sparsity_cast(ca.mtimes(A, ca.vertcat(*grad_vals)), gsp))
        else:
            grad = ca.MX(nw, 1)
        if j_vals:
            rows, cols = np.concatenate(j_rows), np.concatenate(j_cols)
            jsp_all, pos = _ccs(ng, nw, rows, cols)
            inv = np.empty_like(pos)
            inv[pos] = np.arange(pos.size)
            jac_g = ca.sparsity_cast(ca.vertcat(*j_vals)[inv.tolist()], jsp_all)
        else:
            jac_g = ca.MX(ng, nw)
        if h_vals:
            rows, cols = np.concatenate(h_rows), np.concatenate(h_cols)
            hsp_all, A = _summed(nw, nw, rows, cols)
            hess = ca.sparsity_cast(ca.mtimes(A, ca.vertcat(*h_vals)), hsp_all)
        else:
            hess = ca.MX(nw, nw)

        d = self.__dict__
        d["w"], d["f"], d["g"] = w, f, g
        d["f_by_name"] = f_by_name
        d["fg_fn"] = ca.Function("nlp_fg", [w], [f, g])
        d["terms_fn"] = ca.Function("nlp_terms", [w], [ca.vertcat(*f_by_name.values()) if f_by_name else ca.MX(0, 1)])
        d["grad_f_fn"] = ca.Function("nlp_grad_f", [w, p], [f, grad], ["x", "p"], ["f", "grad_f_x"])
        d["jac_g_fn"] = ca.Function("nlp_jac_g", [w, p], [g, jac_g], ["x", "p"], ["g", "jac_g_x"])
        d["jac_fg_fn"] = ca.Function(
            "nlp_jac_fg", [w, p], [f, grad, g, jac_g], ["x", "p"], ["f", "grad_f_x", "g", "jac_g_x"]
        )
        d["hess_triu_fn"] = ca.Function(
            "nlp_hess_l", [w, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
        )
        full = hess + ca.tril(hess.T, False)
        d["hess_full_fn"] = ca.Function(
            "nlp_hess_l", [w, p, lam_f, lam_g], [full], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
        )
        d["jacobian_sparsity"] = jac_g.sparsity()

    @property
    def numeric(self) -> NumericNLP:
        """The NLP evaluated with numpy arrays and scipy matrices, without the CasADi graph."""
        if self._numeric is None:
            self._numeric = NumericNLP(self)
        return self._numeric


_MX_NAMES = frozenset(
    ("w", "f", "g", "f_by_name", "fg_fn", "terms_fn", "grad_f_fn", "jac_g_fn", "jac_fg_fn", "hess_triu_fn")
    + ("hess_full_fn", "jacobian_sparsity")
)


CHUNK = 1024  # stages per mapped call of a numeric evaluation (a map's set-up grows with its size)


class _Batch:
    """A stage kernel evaluated over n stages with numpy arrays, in chunks of CHUNK stages, through
    CasADi's zero-copy buffers: inputs (n, d) and outputs (n, d) C-ordered, i.e. column-major (d, n)."""

    def __init__(self, fn: ca.Function, n: int, split: bool = False):
        self.n = n
        self.sizes = [fn.nnz_out(i) for i in range(fn.n_out())]
        c = min(n, CHUNK)
        self.parts = []
        for start, size in [(s, c) for s in range(0, n - n % c, c)] + ([(n - n % c, n % c)] if n % c else []):
            if not self.parts or self.parts[-1][2] != size:
                buf, trig = StageNLP._mapped(fn, size, split).buffer()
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

    def __init__(self, nlp: StageNLP):
        self.nlp = nlp
        self.nw, self.ng = nlp.nw, nlp.ng
        self.groups = []
        names = []
        for k0, k1, kg, k2, env in nlp._kernels:
            n, m, pl = env["n"], env["m"], env["places"]
            contiguous = np.array_equal(env["partner"], env["stages"] + 1) and (
                n == 1 or bool(np.all(np.diff(env["stages"]) == 1))
            )
            grp = dict(
                env=env,
                n=n,
                m=m,
                first=int(env["stages"][0]),
                contiguous=contiguous,
                params=np.ascontiguousarray(env["params"].T),
                lam_index=np.ascontiguousarray(env["rows"].T),
                kernels={"values": k0, "jac": k1, "grad": kg, "hess": k2},
                has={
                    "values": True,
                    "jac": bool(m and pl["j_rows"].size),
                    "grad": bool(env["objs"] and pl["g_idx"].size),
                    "hess": bool(pl["h_rows"].size),
                },
                names=[b.name for b in env["objs"]],
            )
            self.groups.append(grp)
            names += grp["names"]
        self.names = list(dict.fromkeys(names))
        self._jac_sp = self._hess_sp = self._jac_rc = None

    def _eval(self, grp, which: str, *args):
        """A group's kernel over its stages; the batch (its maps) is made on first use."""
        key = "_batch_" + which
        if key not in grp:
            grp[key] = _Batch(grp["kernels"][which], grp["n"], split=which in ("jac", "hess"))
        return grp[key](*args)

    def _jac_triplets(self):
        """(rows, cols) of the Jacobian's entries in the kernels' order (int32)."""
        if self._jac_rc is None:
            pls = [g["env"]["places"] for g in self.groups if g["has"]["jac"]]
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
                keep = grp["env"]["places"]["j_keep"]
                vals.append(self._eval(grp, "jac", zk, zn, grp["params"])[0].ravel()[keep])
        return np.concatenate(vals) if vals else np.zeros(0)

    def _hess_structure(self):
        # the Hessian's upper triangle: entries at the same place are summed
        if self._hess_sp is None:
            nw = self.nw
            pls = [g["env"]["places"] for g in self.groups if g["has"]["hess"]]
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
        env = grp["env"]
        if grp["contiguous"]:
            a = grp["first"]
            return W[a : a + grp["n"]], W[a + 1 : a + 1 + grp["n"]]
        return W[env["stages"]], W[env["partner"]]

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
                pl = grp["env"]["places"]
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
                keep = grp["env"]["places"]["h_keep"]
                vals.append(self._eval(grp, "hess", zk, zn, grp["params"], lb, sg)[0].ravel()[keep])
        data = np.bincount(inverse, weights=np.concatenate(vals), minlength=nnz) if vals else np.zeros(0)
        return _csc(data, indices, indptr, (self.nw, self.nw))


def _csc(data, indices, indptr, shape):
    import scipy.sparse as sps  # here: values alone (residuals, every solve's summary) need no scipy

    return sps.csc_matrix((data, indices, indptr), shape=shape)
