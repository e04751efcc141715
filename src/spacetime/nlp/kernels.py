"""The kernels of a group of blocks: one SX function for the values, one each for the Jacobian,
the gradient and the Hessian of the Lagrangian, over one stage and its partner; and where their
outputs land in the NLP's global vectors and matrices."""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import casadi as ca
import numpy as np

from spacetime.core.machine import cores

THREADED_FROM = 20_000  # instructions of one stage's kernel


@dataclass
class KernelGroup:
    """Blocks that act on the same stages (and partners), their kernels and the index arithmetic
    that places the kernels' outputs: ``places`` has the Jacobian's (row, col), the gradient's
    index and the Hessian's (row ≤ col) of each output entry, stage-major, and ``*_keep`` masks
    for entries on the last stage's padding (derivatives with respect to constants)."""

    blocks: list
    stages: np.ndarray  # (n,)
    partner: np.ndarray  # (n,) the stage of each one's second argument
    cons: list  # the constraint blocks, in row order
    objs: list  # the objective blocks
    rows: np.ndarray  # (m, n) global constraint rows
    params: np.ndarray  # (p, n) the blocks' parameters stacked
    places: dict
    values: ca.Function  # (z_k, z_partner, p) -> (r (m,), terms (n_objs,))
    jac: ca.Function  # -> nonzeros of ∂r/∂(z_k, z_partner)
    grad: ca.Function  # -> nonzeros of ∂Σterms/∂(z_k, z_partner)
    hess: ca.Function  # (…, λ (m,), σ) -> nonzeros of the upper triangle of ∇²(σ Σterms + λᵀ r)
    key: str = ""  # a digest of the blocks' functions (the derivation's, ``_derived``)

    @property
    def n(self) -> int:
        return int(self.stages.size)

    @property
    def m(self) -> int:
        return int(self.rows.shape[0])

    def derivative_kernels(self) -> dict[str, ca.Function]:
        """The derivative kernels that are ever evaluated (what a compiler may compile)."""
        out = {}
        if self.m:
            out["jac"] = self.jac
        if self.objs:
            out["grad"] = self.grad
        out["hess"] = self.hess
        return out


def _instructions(fn: ca.Function) -> int:
    try:
        return fn.n_instructions()
    except RuntimeError:  # a compiled kernel (an external function) has no instruction list
        return 0


def mapped(fn: ca.Function, n: int, split: bool = False) -> ca.Function:
    """fn over n stages. ``split``: a kernel heavy enough (THREADED_FROM instructions a stage) is
    evaluated by all cores, the stages shared out (measured on the humanoid's jump, 60
    stages: Hessian 126 → 77 ms, Jacobian 29 → 24 ms on 2 cores; on luxo's small kernels
    the threads' start-up costs more than they save: 2.5 → 3.2 ms)."""
    if n == 1:
        return fn
    if split and cores() > 1 and _instructions(fn) >= THREADED_FROM:
        return fn.map(n, "thread", cores())
    return fn.map(fn.name() + "_map", "serial", n, [], [])


def uses(expr: ca.SX, names: set) -> bool:
    """Whether the expression involves any of the named symbols (its free symbols, read off the
    graph: ca.depends_on builds a Jacobian's sparsity, 0.23 s of the humanoid's build)."""
    return any(v.name() in names for v in ca.symvar(expr))


def _nonzeros(x: ca.SX) -> ca.SX:
    return ca.vertcat(*x.nonzeros()) if x.nnz() else ca.SX(0, 1)


class KernelSymbols:
    """The symbols of one stage and its partner that every group's kernels are written in."""

    def __init__(self, nz: int):
        self.nz = nz
        self.zs = ca.SX.sym("zk", nz)
        self.zn = ca.SX.sym("zn", nz)
        self.zz = ca.vertcat(self.zs, self.zn)
        self.zn_names = {self.zn[i].name() for i in range(nz)}
        self.zz_names = self.zn_names | {self.zs[i].name() for i in range(nz)}


def derive(gi: int, blocks: list, syms: KernelSymbols, nw: int) -> tuple[KernelGroup, dict]:
    """The group's kernels by exact differentiation, and what they say of the NLP:
    {"coupling": block names that tie stages together, "linear": the constraints' Jacobian is
    constant, "constant_hessian": the Lagrangian's Hessian is}.

    The differentiation depends on the blocks' functions only, not on their stages: it is kept
    (``_DERIVED``, by the functions' serialized text) and reused by any later NLP whose group has
    the same functions — a moved keyframe, a re-solve's window, a sweep's next point (the
    humanoid's: 0.7 s of its 0.9 s build)."""
    stages, partner = blocks[0].stages, blocks[0].partner
    n = stages.size
    cons = [b for b in blocks if not b.objective]
    objs = [b for b in blocks if b.objective]
    d = _derived(blocks, syms)
    coupling = {  # constraints other than the chain's links that tie two stages together
        b.name.split("@")[0]
        for b, reads_next in zip(cons, d["cons_read_next"])
        if not b.chain and (not np.array_equal(b.partner, b.stages + 1) or reads_next)
    }
    facts = {"coupling": coupling, "linear": d["linear"], "constant_hessian": d["constant_hessian"]}
    P = d["P"]
    rows = np.vstack([b.rows for b in cons]) if cons else np.zeros((0, n), dtype=np.int64)
    group = KernelGroup(
        blocks=blocks,
        stages=stages,
        partner=partner,
        cons=cons,
        objs=objs,
        rows=rows,
        params=np.vstack([b.params for b in blocks]) if P.numel() else np.zeros((0, n)),
        places=places(
            syms.nz, nw, stages, partner, d["jac"].sparsity(), d["grad"].sparsity(), d["hess"].sparsity(), rows
        ),
        **_kernels(d, gi),
        key=d["key"],
    )
    return group, facts


def _kernels(d: dict, gi: int) -> dict:
    """The group's four kernel functions, made once per derivation (making them costs as much
    as a rebuild's other work: the humanoid's, 0.2 s) and shared by every NLP that reuses it."""
    if "kernels" not in d:
        zs, zn, P = d["zs"], d["zn"], d["P"]
        d["kernels"] = {
            # values, Jacobian and gradient in separate kernels: a mapped call evaluates all of its
            # outputs, and IPOPT asks for f and g about twice as often as for their derivatives
            "values": ca.Function(f"group{gi}", [zs, zn, P], [d["r"], d["terms"]]),
            "jac": ca.Function(f"group{gi}_jac", [zs, zn, P], [_nonzeros(d["jac"])]),
            "grad": ca.Function(f"group{gi}_grad", [zs, zn, P], [_nonzeros(d["grad"])]),
            "hess": ca.Function(f"group{gi}_hess", [zs, zn, P, d["lam"], d["sigma"]], [_nonzeros(d["hess"])]),
        }
    return dict(d["kernels"])


_DERIVED: OrderedDict = OrderedDict()  # content key → the symbolic derivatives of a group
DERIVED_KEPT = 256


def _derived(blocks: list, syms: KernelSymbols) -> dict:
    """The symbolic values and derivatives of a group's blocks (see ``derive``), from the cache
    when the same functions were differentiated before."""
    h = hashlib.sha256(f"{syms.nz}".encode())
    for b in blocks:
        h.update(b.fn.serialize().encode())
        h.update(f"|{b.params.shape[0]}|{b.objective}|".encode())
    key = h.hexdigest()
    if key in _DERIVED:
        _DERIVED.move_to_end(key)
        return _DERIVED[key]
    zs, zn, zz, nz = syms.zs, syms.zn, syms.zz, syms.nz
    cons = [b for b in blocks if not b.objective]
    objs = [b for b in blocks if b.objective]
    pks = [ca.SX.sym(f"p{j}", b.params.shape[0]) for j, b in enumerate(blocks)]
    out = {id(b): b.fn(zs, zn, pk) for b, pk in zip(blocks, pks)}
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
    d = {
        "key": key,
        "zs": zs,
        "zn": zn,
        "P": ca.vertcat(*pks),
        "r": r,
        "terms": terms,
        "jac": jac,
        "grad": grad,
        "hess": hess,
        "lam": lam,
        "sigma": sigma,
        "cons_read_next": [uses(out[id(b)], syms.zn_names) for b in cons],
        "linear": not (jac.nnz() and uses(jac, syms.zz_names)),
        "constant_hessian": not (hess.nnz() and uses(hess, syms.zz_names)),
    }
    _DERIVED[key] = d
    while len(_DERIVED) > DERIVED_KEPT:
        _DERIVED.popitem(last=False)
    return d


def places(nz: int, nw: int, stages, partner, jsp, gsp, hsp, rows) -> dict:
    """Global positions of a group's kernel outputs, stage-major (the order of a mapped
    output's nonzeros): Jacobian (row, col), gradient index, Hessian (row ≤ col); entries on
    the last stage's padding (derivatives with respect to constants) are marked ``keep`` False."""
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
