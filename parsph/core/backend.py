"""Which implementation runs the pair loops: "numba" (compiled, parsph.core.compiled; the
default when numba imports) or "numpy" (the vectorised reference). Both give the same
numbers to round-off (tests/test_compiled.py); docs/performance.md has what each costs.

The choice is process-wide, like numba's own NUMBA_DISABLE_JIT: `python -m parsph
--backend numpy`, or PARSPH_BACKEND=numpy in the environment, or use() before a run.
"""
import os

NAMES = ("numba", "numpy")
_state = {"name": None}


def available():
    """True if numba imports (it is installed by tools/setup_env.sh)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def use(name):
    """Select the backend; ValueError for an unknown name, ImportError without numba."""
    if name not in NAMES:
        raise ValueError(f"backend {name!r}: allowed: {', '.join(NAMES)}")
    if name == "numba" and not available():
        raise ImportError("backend numba: numba is not installed (pip install numba)")
    _state["name"] = name


def name():
    """The backend in use (chosen on first call when use() was not called)."""
    if _state["name"] is None:
        env = os.environ.get("PARSPH_BACKEND")
        _state["name"] = env if env in NAMES else ("numba" if available() else "numpy")
    return _state["name"]


def compiled():
    """parsph.core.compiled when the numba backend is in use, else None."""
    if name() != "numba":
        return None
    from parsph.core import compiled as mod
    return mod
