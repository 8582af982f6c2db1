"""The same `casadi.Function`, compiled to C and cached on disk.

CasADi evaluates an SX Function in its virtual machine; the C code it generates for
the same Function, compiled with the system's C compiler, runs 2-4x faster on the
transmission's Newton steps. :func:`compiled` returns that compiled twin (same inputs,
outputs and numbers: no fast-math, no reordering of floating-point operations), or the
Function itself where compiling is off or impossible. It never changes a model: the
expressions still come from the one function that builds them.

The cache key is the SHA-256 of the generated C source, the compiler command and the
CasADi version, so a changed model or parameter (both are constants in the code) gets a
new library. Libraries land in ``$CVPST_CACHE_DIR`` (default
``$XDG_CACHE_HOME/cvpst`` or ``~/.cache/cvpst``), written atomically, so parallel
workers may share the directory. ``CVPST_COMPILE=0`` turns compiling off; ``CC`` names
the compiler (default ``cc``).
"""
from __future__ import annotations

import hashlib
import os
import shlex
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

#: compiler flags: optimised, position independent, no fast-math (same numbers as CasADi's VM)
FLAGS = ("-O2", "-fPIC", "-shared")
#: Functions smaller than this many SX instructions are not worth a library
MIN_INSTRUCTIONS = 30

_warned = False


def enabled() -> bool:
    """Whether :func:`compiled` compiles (``CVPST_COMPILE`` is not ``0``/``false``/``no``)."""
    return os.environ.get("CVPST_COMPILE", "1").strip().lower() not in ("0", "false", "no", "off")


def cache_dir() -> Path:
    """Where compiled libraries are kept."""
    if os.environ.get("CVPST_CACHE_DIR"):
        return Path(os.environ["CVPST_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cvpst"


def compiled(f: ca.Function, derivatives: bool = False) -> ca.Function:
    """``f`` compiled to C (a `casadi.external` on a cached shared library), or ``f``.

    ``derivatives``: also compile its first-order forward and reverse derivatives, so that
    CasADi can differentiate expressions that call it once (a compiled Function has no
    symbolic derivatives of its own). Falls back to ``f`` with one warning per process when the compiler fails; silently
    when compiling is off or ``f`` is too small to gain.
    """
    if not enabled() or not f.is_a("SXFunction") or f.n_instructions() < MIN_INSTRUCTIONS:
        return f
    try:
        return _load(f, derivatives)
    except (OSError, subprocess.CalledProcessError, RuntimeError) as exc:
        global _warned
        if not _warned:
            warnings.warn(f"cvpst: compiling CasADi functions failed ({exc}); using CasADi's interpreter "
                          "(slower, same numbers). Set CVPST_COMPILE=0 to silence this.", RuntimeWarning,
                          stacklevel=2)
            _warned = True
        return f


def _load(f: ca.Function, derivatives: bool) -> ca.Function:
    compiler = shlex.split(os.environ.get("CC", "cc"))
    with tempfile.TemporaryDirectory(prefix="cvpst-cg-") as tmp:
        gen = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False})
        for part in [f] + ([f.forward(1), f.reverse(1)] if derivatives else []):
            gen.add(part)
        gen.generate(tmp + os.sep)
        source = Path(tmp, f"{f.name()}.c").read_bytes()
        key = hashlib.sha256(b"\0".join([source, " ".join(compiler + list(FLAGS)).encode(),
                                         ca.__version__.encode()])).hexdigest()[:32]
        target = cache_dir() / f"{f.name()}-{key}.so"
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            fd, partial = tempfile.mkstemp(suffix=".so", dir=target.parent)
            os.close(fd)
            try:
                subprocess.run([*compiler, *FLAGS, "-o", partial, str(Path(tmp, f"{f.name()}.c")), "-lm"],
                               check=True, capture_output=True)
                os.replace(partial, target)  # atomic: a reader sees the whole library or none
            finally:
                if os.path.exists(partial):
                    os.unlink(partial)
    return ca.external(f.name(), str(target))
