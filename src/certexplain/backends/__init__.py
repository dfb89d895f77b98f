"""Backends: each compiles the IR for one consumer. Registered here, in one place.

Imported lazily (PEP 562), so the per-tick runtime path never loads z3 or casadi."""
from importlib import import_module

_WHERE = {
    "compile_envelope": "runtime", "compile_expr": "runtime", "PythonCode": "runtime",
    "NumpyEval": "batch", "evaluate_batch": "batch", "prepare_columns": "batch",
    "Z3Encoder": "z3backend", "SmtLibWriter": "smtlib", "script": "smtlib",
    "CasadiEncoder": "casadi_backend",
}
# backend name -> the walker class that implements it
BACKENDS = {"runtime": "PythonCode", "numpy": "NumpyEval", "z3": "Z3Encoder",
            "smtlib": "SmtLibWriter", "casadi": "CasadiEncoder"}

__all__ = sorted(_WHERE) + ["BACKENDS", "backend"]


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def backend(name: str):
    """The walker class of a backend by name (runtime, numpy, z3, smtlib, casadi)."""
    if name not in BACKENDS:
        raise KeyError(f"no backend {name!r} (known: {', '.join(BACKENDS)})")
    return __getattr__(BACKENDS[name])
