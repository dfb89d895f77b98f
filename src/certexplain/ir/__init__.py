"""The envelope language's IR: types, hash-consed nodes, parser, rewrites, the walker and
the lowering passes (ir/passes). Imports nothing from `backends/`."""
from .nodes import Node, const, var, aux, field, quantifier, QUANTIFIERS, show, TRUE, FALSE, conj, disj, cmp, ite, implies, neg_bool, interned
from .types import Type, REAL, INT, BOOL, STR, enum
from .parse import parse, Scope, ExprError, LIMITS, Limits
from .walk import (fold, Walker, UnsupportedOperatorError, iter_nodes, post_order, variables,
                   parameters, substitute, depth, fields, free_binders)
from .rewrite import nnf, margin, atoms

__all__ = ["Node", "const", "var", "aux", "field", "quantifier", "QUANTIFIERS", "fields",
           "free_binders", "show", "TRUE", "FALSE", "conj", "disj", "cmp", "ite",
           "implies", "neg_bool", "interned",
           "Type", "REAL", "INT", "BOOL", "STR", "enum", "parse", "Scope", "ExprError", "LIMITS",
           "Limits", "fold", "Walker", "UnsupportedOperatorError", "iter_nodes", "post_order",
           "variables", "parameters", "substitute", "depth", "nnf", "margin", "atoms"]
