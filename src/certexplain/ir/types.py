"""Value types of the envelope language."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Type:
    """`kind` is real, int, bool, enum or str (a string literal not yet tied to an enum)."""
    kind: str
    values: tuple[str, ...] = ()
    name: str = ""          # enum: the variable (or 'behaviour') that declares the values

    @property
    def numeric(self) -> bool:
        return self.kind in ("real", "int")

    def __str__(self) -> str:
        if self.kind == "enum":
            return f"enum {self.name}{{{', '.join(self.values)}}}"
        return self.kind


REAL = Type("real")
INT = Type("int")
BOOL = Type("bool")
STR = Type("str")


def enum(name: str, values) -> Type:
    return Type("enum", tuple(values), name)


def join_numeric(a: Type, b: Type) -> Type:
    return INT if a.kind == "int" and b.kind == "int" else REAL
