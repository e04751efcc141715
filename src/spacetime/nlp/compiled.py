"""Compiled stage kernels: C from CasADi's code generator, built by the system's C compiler, and
cached on disk under a hash of the generated code (which encodes the character and the task's
structure), so a second solve of the same character and task compiles nothing.

Only the small per-stage kernels are compiled (never the mapped NLP), and only the derivative
kernels (Jacobian, gradient, Hessian blocks): the solver never asks for their derivatives.
Without a compiler, kernels stay interpreted and one line says so.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca

FLAGS = ("-O1", "-shared", "-fPIC")
_warned = False


def cache_dir() -> Path:
    """$SPACETIME_CACHE, else $XDG_CACHE_HOME/spacetime, else ~/.cache/spacetime; kernels/ below."""
    base = os.environ.get("SPACETIME_CACHE")
    if base:
        return Path(base) / "kernels"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "spacetime" / "kernels"


def compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


# kernels larger than this stay interpreted: gcc's time grows faster than linearly in the code
# size (the humanoid's 320 000-instruction Hessian kernel: 50 s at -O1 for 1.8× the speed of
# CasADi's virtual machine; at -O0, 20 s, and tcc, 0.3 s, it runs no faster than the machine),
# while luxo's kernels compile in 2 s together and run 4× faster
MAX_INSTRUCTIONS = 50_000


class Compiler:
    """Turns CasADi functions into compiled externals (``many``: several at once, compiled in
    parallel), counting what it compiled, reused from the cache and left interpreted."""

    def __init__(self, directory: Path | None = None, max_instructions: int = MAX_INSTRUCTIONS):
        self.dir = directory or cache_dir()
        self.cc = compiler()
        self.max_instructions = max_instructions
        self.compiled = 0
        self.reused = 0
        self.interpreted = 0
        self.seconds = 0.0

    def __call__(self, fn: ca.Function) -> ca.Function:
        return self.many([fn])[0]

    def many(self, fns: list) -> list:
        import time
        from concurrent.futures import ThreadPoolExecutor

        global _warned
        if self.cc is None:
            if not _warned:
                print("note: no C compiler (cc/gcc) found: stage functions stay interpreted", file=sys.stderr)
                _warned = True
            self.interpreted += len(fns)
            return list(fns)
        t0 = time.perf_counter()
        out = list(fns)
        jobs = []  # (index, source path, library path)
        with tempfile.TemporaryDirectory() as tmp:
            for i, fn in enumerate(fns):
                if fn.n_instructions() > self.max_instructions:
                    self.interpreted += 1
                    continue
                name = fn.name()
                cg = ca.CodeGenerator(f"{name}_{i}.c", {"with_header": False})
                cg.add(fn)
                cg.generate(tmp + "/")
                src = Path(tmp) / f"{name}_{i}.c"
                key = hashlib.sha256(src.read_bytes() + " ".join(FLAGS).encode() + ca.__version__.encode())
                lib = self.dir / f"{name}_{key.hexdigest()[:20]}.so"
                if lib.exists():
                    self.reused += 1
                    out[i] = ca.external(name, str(lib))
                else:
                    jobs.append((i, src, lib))
            if jobs:
                self.dir.mkdir(parents=True, exist_ok=True)
                with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
                    results = list(pool.map(lambda job: self._build(*job[1:]), jobs))
                for (i, _, lib), ok in zip(jobs, results):
                    if ok:
                        self.compiled += 1
                        out[i] = ca.external(fns[i].name(), str(lib))
                    else:
                        self.interpreted += 1
        self.seconds += time.perf_counter() - t0
        return out

    def _build(self, src: Path, lib: Path) -> bool:
        part = lib.with_suffix(f".{os.getpid()}.{abs(hash(src))}.tmp")
        r = subprocess.run([self.cc, *FLAGS, "-o", str(part), str(src)], capture_output=True, text=True)
        if r.returncode != 0:
            print(
                f"note: compiling {src.name} failed ({r.stderr.strip()[:200]}); it stays interpreted", file=sys.stderr
            )
            return False
        os.replace(part, lib)  # atomic: a concurrent solve sees a whole library or none
        return True
