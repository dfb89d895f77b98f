"""The envelope language's IR: types, nodes, parser, rewrites and the walker.

Imports nothing from `backends/`."""
from .nodes import Node, const, show, TRUE, FALSE
from .types import Type, REAL, INT, BOOL, STR, enum
from .parse import parse, Scope, ExprError
from .walk import fold, Walker, UnsupportedOperatorError, iter_nodes, variables, parameters
from .rewrite import nnf, margin, defined, defined_lazy

__all__ = ["Node", "const", "show", "TRUE", "FALSE", "Type", "REAL", "INT", "BOOL", "STR",
           "enum", "parse", "Scope", "ExprError", "fold", "Walker", "UnsupportedOperatorError",
           "iter_nodes", "variables", "parameters", "nnf", "margin", "defined", "defined_lazy"]
