"""The C templates of the IR operators: the native target's translation table, one entry per
operator of the runtime's (backends/runtime.py TABLE), over operand names.

Each template is the runtime's operation on float64 (or int64 / int for ints, bools and
enums) in C99: the same operation, the same operand order, so the same rounding. The
operators that may fail (a division by zero, the square root of a negative number, a
failed guard) have their failure test in FAILS; the code generator jumps to the block's
fail label there, where the runtime raises."""
from __future__ import annotations

TABLE = {
    "add": "{0} + {1}", "sub": "{0} - {1}", "mul": "{0} * {1}", "div": "{0} / {1}",
    "neg": "-{0}", "abs": "fabs({0})", "sqrt": "sqrt({0})", "to_real": "(double){0}",
    "strict": "({0} != 0.0) ? {0} : -0x1p-1074",
    "lt": "{0} < {1}", "le": "{0} <= {1}", "gt": "{0} > {1}", "ge": "{0} >= {1}",
    "eq": "{0} == {1}", "ne": "{0} != {1}", "not": "!{0}",
    "finite": "-0x1.fffffffffffffp+1023 <= {0} && {0} <= 0x1.fffffffffffffp+1023",
    "guard": "{1}",
}
# int operands (int64): abs has no libm call, strict reads a C int
INT_TABLE = {**TABLE, "abs": "({0} < 0LL) ? -{0} : {0}", "strict": "({0} != 0LL) ? (double){0} : -0x1p-1074"}

# operator -> the test (over its operands) under which the runtime raises
FAILS = {
    "div": "{1} == 0.0",                # ZeroDivisionError (0.0 and -0.0 alike)
    "sqrt": "{0} < 0.0",                # math.sqrt: ValueError below zero (not -0.0, not NaN)
    "guard": "!{0}",                    # _undefined()
}

# quantifier accumulators: initial value and the step per present member
INIT = {"all": "1", "any": "0", "count": "0LL", "qmin": "CX_INF", "qmax": "-CX_INF"}
STEP = {"all": "if (!{b}) {{ {t} = 0; }}", "any": "if ({b}) {{ {t} = 1; }}",
        "count": "if ({b}) {{ {t} += 1LL; }}", "sum": "{t} = {t} + {b};",
        "qmin": "if ({b} < {t}) {{ {t} = {b}; }}", "qmax": "if ({b} > {t}) {{ {t} = {b}; }}"}

# the check where a non-finite value would be absorbed (the runtime's `x - x`)
NONFINITE = "!({0} - {0} == 0.0)"

CTYPE = {"real": "double", "int": "long long", "bool": "int", "enum": "int"}


def literal_real(x: float) -> str:
    """An exact C literal of a float64 (hexadecimal, C99)."""
    if x != x or x in (float("inf"), float("-inf")):
        return "CX_NAN" if x != x else ("CX_INF" if x > 0 else "(-CX_INF)")
    h = x.hex()
    return h if not h.startswith("-") else f"({h})"


def literal_int(k: int) -> str:
    return f"{k}LL" if k >= 0 else f"({k}LL)"


__all__ = ["TABLE", "INT_TABLE", "FAILS", "INIT", "STEP", "NONFINITE", "CTYPE", "literal_real",
           "literal_int"]
