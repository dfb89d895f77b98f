"""Backends: each compiles the IR for one consumer. Registered here, in one place."""
from .runtime import compile_envelope, compile_expr, PythonCode
from .batch import NumpyEval, evaluate_batch, prepare_columns
from .z3backend import Z3Encoder
from .smtlib import SmtLibWriter, script
from .casadi_backend import CasadiEncoder

BACKENDS = {"runtime": PythonCode, "numpy": NumpyEval, "z3": Z3Encoder, "smtlib": SmtLibWriter,
            "casadi": CasadiEncoder}

__all__ = ["compile_envelope", "compile_expr", "PythonCode", "NumpyEval", "evaluate_batch",
           "prepare_columns", "Z3Encoder", "SmtLibWriter", "script", "CasadiEncoder", "BACKENDS"]
