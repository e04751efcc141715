"""The order of a sweep: which points start cold (the roots) and which solved neighbour every
other point starts from (continuation).

Neighbours differ by one step along one numeric axis (a name axis, such as the solver, splits
the sweep into parts that share no start). Each part gets roots in proportion to its size, at
least one: its longest axis is cut into that many blocks and each block's centre is a root
(centred, so that a root's two sides can run at once). A breadth-first search from all the
roots at once then gives every other point its parent, the nearest root's path to it: a point
is solved once its parent is finished, from the parent's motion when that solved, else from
another solved neighbour, else cold.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass


@dataclass
class Plan:
    roots: list[int]
    parent: list[int | None]  # per point: the point it starts from (None: a root, cold)
    children: list[list[int]]
    neighbours: list[list[int]]
    order: list[int]  # breadth first from the roots


def plan(grid: list[tuple], numeric: list[bool], mode: str, roots: int = 1) -> Plan:
    """The plan of the points whose grid indices are ``grid`` (one tuple per point)."""
    n = len(grid)
    if mode == "zip":
        grid = [(i,) for i in range(n)]
        numeric = [all(numeric)]
    where = {g: i for i, g in enumerate(grid)}
    neighbours: list[list[int]] = [[] for _ in range(n)]
    for i, g in enumerate(grid):
        for a, num in enumerate(numeric):
            if not num:
                continue
            for d in (-1, 1):
                h = g[:a] + (g[a] + d,) + g[a + 1 :]
                j = where.get(h)
                if j is not None:
                    neighbours[i].append(j)
    parts = _components(neighbours)
    share = _shares([len(p) for p in parts], max(roots, len(parts)))
    chosen: list[int] = []
    for part, k in zip(parts, share):
        chosen += _roots_of(part, grid, numeric, k)
    parent: list[int | None] = [None] * n
    seen = set(chosen)
    order = list(chosen)
    queue = deque(chosen)
    while queue:
        i = queue.popleft()
        for j in neighbours[i]:
            if j not in seen:
                seen.add(j)
                parent[j] = i
                order.append(j)
                queue.append(j)
    children: list[list[int]] = [[] for _ in range(n)]
    for j, p in enumerate(parent):
        if p is not None:
            children[p].append(j)
    return Plan(chosen, parent, children, neighbours, order)


def _components(neighbours: list[list[int]]) -> list[list[int]]:
    seen, parts = set(), []
    for s in range(len(neighbours)):
        if s in seen:
            continue
        part, stack = [], [s]
        seen.add(s)
        while stack:
            i = stack.pop()
            part.append(i)
            for j in neighbours[i]:
                if j not in seen:
                    seen.add(j)
                    stack.append(j)
        parts.append(sorted(part))
    return parts


def _shares(sizes: list[int], total: int) -> list[int]:
    """Roots per part: at least one each, the rest in proportion to size (largest remainders)."""
    share = [1] * len(sizes)
    extra = min(total, sum(sizes)) - len(sizes)
    if extra > 0:
        whole = sum(sizes)
        want = [extra * s / whole for s in sizes]
        add = [int(w) for w in want]
        rest = sorted(range(len(sizes)), key=lambda i: want[i] - add[i], reverse=True)
        for i in rest[: extra - sum(add)]:
            add[i] += 1
        share = [min(s, 1 + a) for s, a in zip(sizes, add)]
    return share


def _roots_of(part: list[int], grid: list[tuple], numeric: list[bool], k: int) -> list[int]:
    """k points of a part: the centres of k blocks along its longest numeric axis."""
    axes = [a for a, num in enumerate(numeric) if num]
    if len(part) == 1 or not axes:
        return part[:1]
    span = {a: sorted({grid[i][a] for i in part}) for a in axes}
    long = max(axes, key=lambda a: len(span[a]))
    centre = {a: span[a][len(span[a]) // 2] for a in axes}
    values = span[long]
    k = min(k, len(part))
    out: list[int] = []
    for b in range(k):
        lo, hi = b * len(values) // k, (b + 1) * len(values) // k
        block = values[lo:hi] or values[-1:]
        target = dict(centre)
        target[long] = block[len(block) // 2] if len(block) % 2 else block[len(block) // 2 - 1 + (b >= k / 2)]
        best = min(
            (i for i in part if i not in out),
            key=lambda i: sum(abs(grid[i][a] - target[a]) for a in axes),
        )
        out.append(best)
    return out
