"""One corpus of example expressions, evaluated by every backend (pysmt's examples.py idea).

Each entry: (expression, state, expected value). Expected values are written out by hand."""
from __future__ import annotations


CORPUS_SPEC = """
[envelope]
id = "corpus"
version = "1"

[parameters]
k = { value = 1.5 }
n0 = { value = 2, type = "int" }

[state.s]
a    = { type = "real", range = [-10, 10] }
b    = { type = "real", range = [-10, 10] }
n    = { type = "int", range = [-5, 5] }
flag = { type = "bool" }
mode = { type = "enum", values = ["slow", "fast", "off"] }

[define]
hyp = "sqrt(s.a * s.a + s.b * s.b)"

[constraints.any]
holds = "s.a >= -10"

[behaviours]
go = { requires = ["any"], fallback = "stop" }
stop = { requires = [], terminal = true }

[policy]
nominal = "go"
"""

S1 = {"s.a": 3.0, "s.b": 4.0, "s.n": 3, "s.flag": True, "s.mode": "fast"}
S2 = {"s.a": -2.5, "s.b": 0.5, "s.n": -1, "s.flag": False, "s.mode": "off"}

# numeric expressions
NUMERIC = [
    ("s.a + s.b", S1, 7.0), ("s.a - s.b * 2", S1, -5.0), ("s.a / 4", S2, -0.625),
    ("s.a ** 2", S2, 6.25), ("s.b ** 3", S2, 0.125), ("s.a ** -1", S1, 1 / 3), ("-s.a", S2, 2.5),
    ("abs(s.a - s.b)", S2, 3.0), ("min(s.a, s.b, 1)", S1, 1.0), ("max(s.a, 2)", S2, 2.0),
    ("sqrt(s.a * s.a + s.b * s.b)", S1, 5.0), ("hyp + 1", S1, 6.0),
    ("s.a if s.flag else s.b", S1, 3.0), ("s.a if s.flag else s.b", S2, 0.5),
    ("s.n * 2 + 1", S1, 7), ("s.n / 2", S2, -0.5), ("P.k * s.n", S1, 4.5), ("P.n0 + s.n", S2, 1),
    ("(s.a if s.mode == 'slow' else 2) - P.k", S1, 0.5), ("0.1 + 0.2", S1, 0.30000000000000004),
]

# conditions: (expression, state, holds, margin)
CONDITIONS = [
    ("s.a >= s.b", S1, False, -1.0), ("s.a < s.b", S1, True, 1.0), ("s.a <= 3", S1, True, 0.0),
    ("s.a > 3", S1, False, -5e-324), ("s.a == 3", S1, True, -0.0), ("s.a != 3", S1, False, -5e-324),
    ("s.mode == 'fast'", S1, True, 1.0), ("s.mode != 'fast'", S1, False, -1.0),
    ("not s.flag", S1, False, -1.0), ("s.flag", S2, False, -1.0),
    ("implies(s.flag, s.a > 1)", S1, True, 2.0), ("implies(s.flag, s.a > 1)", S2, True, 1.0),
    ("1 <= s.a < 5", S1, True, 2.0), ("s.a > 0 and s.b > 0", S2, False, -2.5),
    ("s.a > 0 or s.b > 0", S2, True, 0.5), ("not (s.a > 0 or s.b > 0)", S2, False, -0.5),
    ("hyp >= 5", S1, True, 0.0), ("(s.a > 0) if s.flag else (s.b > 0)", S2, True, 0.5),
    ("s.n >= P.n0", S1, True, 1), ("s.flag == False", S2, True, 1.0),
    ("s.a / s.b > 0", S1, True, 0.75),
]
