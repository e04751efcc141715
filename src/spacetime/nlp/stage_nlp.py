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

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from spacetime.nlp.graph import GRAPH_NAMES, build_graph
from spacetime.nlp.kernels import KernelGroup, KernelSymbols, derive
from spacetime.nlp.numeric import NumericNLP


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
    chain: bool = False  # the chain's link x_{k+1} = F(x_k, u_k) (never "coupling" stages)
    # filled by StageNLP
    rows: np.ndarray | None = field(default=None, repr=False)  # (m, n) global row indices


def _bounds(value, m: int, n: int) -> np.ndarray:
    """Bounds given as a scalar, an (m,) vector (the same at every stage) or an (m, n) array."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    return np.broadcast_to(a, (m, n)).copy()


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

    @property
    def is_qp(self) -> bool:
        """Linear constraints and a constant Hessian (after ``build``)."""
        return self.linear_constraints and self.constant_hessian

    def row_stage(self) -> np.ndarray:
        """(ng,) the stage that owns each constraint row."""
        out = np.zeros(self.ng, dtype=np.int64)
        for b in self.cons:
            out[b.rows] = b.stages[None, :]
        return out

    def stage_path_rows(self) -> list[int]:
        """Number of constraint rows of each stage that are not chain links (for FATROP)."""
        counts = np.zeros(self.S, dtype=np.int64)
        for b in self.cons:
            if not b.chain:
                np.add.at(counts, b.stages, b.fn.size1_out(0))
        return counts.tolist()

    def build(self):
        """Create the stage kernels and the index arithmetic that places their values in the global
        vectors and matrices. The CasADi graph of the whole NLP (``fg_fn``, ``jac_g_fn``, … for
        IPOPT, FATROP and sqpmethod) is made on first use; ``numeric`` evaluates without it."""
        self._layout()
        syms = KernelSymbols(self.nz)
        self.linear_constraints = True
        self.constant_hessian = True
        self.coupling: set[str] = set()
        # blocks that act on the same stages share their kernels: a few maps per group instead
        # of several per block (creating a map over 100 000 stages costs about 0.1 s)
        by_stages: dict[tuple, list[Block]] = {}
        for b in self.objs + self.cons:
            by_stages.setdefault((tuple(b.stages.tolist()), tuple(b.partner.tolist())), []).append(b)
        self.groups: list[KernelGroup] = []
        for gi, blocks in enumerate(by_stages.values()):
            group, facts = derive(gi, blocks, syms, self.nw)
            self.coupling |= facts["coupling"]
            self.linear_constraints &= facts["linear"]
            self.constant_hessian &= facts["constant_hessian"]
            self.groups.append(group)
        if self.compile_kernels is not None:  # all at once: the compiler runs them in parallel
            todo = [(g, kind, fn) for g in self.groups for kind, fn in g.derivative_kernels().items()]
            for (g, kind, _), fn in zip(todo, self.compile_kernels.many([fn for _, _, fn in todo])):
                setattr(g, kind, fn)
        self._numeric = None
        self._built = True
        return self

    # ------------------------------------------------------------------ the CasADi graph
    def __getattr__(self, name):
        # fg_fn, jac_g_fn, …: the graph of the whole NLP, made once, when a solver first needs it
        if name in GRAPH_NAMES and self.__dict__.get("_built"):
            self.__dict__.update(build_graph(self))
            return self.__dict__[name]
        raise AttributeError(name)

    @property
    def numeric(self) -> NumericNLP:
        """The NLP evaluated with numpy arrays and scipy matrices, without the CasADi graph."""
        if self._numeric is None:
            self._numeric = NumericNLP(self)
        return self._numeric
