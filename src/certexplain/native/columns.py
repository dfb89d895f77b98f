"""The batch entry of the shared library (not part of the exported controller): numpy
columns in, one `<name>_step` per row, behaviours, margins and bad-reading flags out as
columns, so that Python writes no struct per row. Also the matching of a numpy string
column (UCS4, fixed width) against an enum's values, in C."""
from __future__ import annotations

from .generate import Layout

_IN = {"real": "const double", "int": "const long long", "bool": "const unsigned char",
       "enum": "const int"}


def columns_source(lay: Layout) -> str:
    """C source of `<name>_step_columns` and `<name>_enum_codes` (the binding's helpers)."""
    n, N = lay.name, lay.upper
    lines = ["#include <math.h>", f'#include "{n}.h"', "",
             "#define CX_INF ((double)INFINITY)", "#define CX_NAN ((double)NAN)", "",
             lay.lean, "",
             "/* in[2k]: reading k's values, in[2k+1]: its present flags (unsigned char); bad: zeroed by the caller */",
             f"int {n}_step_columns(int rows, const void *const *in, int request, int *behaviour, "
             "double *margins, unsigned char *bad)", "{", "    int i, e;",
             f"    {n}_readings r;", f"    {n}_memory m;"]
    for k, (v, kind, cf) in enumerate(lay.readings):
        lines.append(f"    {_IN[kind]} *x{k} = ({_IN[kind]} *)in[{2 * k}];")
        lines.append(f"    const unsigned char *p{k} = (const unsigned char *)in[{2 * k + 1}];")
    lines += ["    if (in == 0 || behaviour == 0 || margins == 0 || bad == 0) { return 1; }",
              "    for (i = 0; i < rows; i++) {"]
    for k, (v, kind, cf) in enumerate(lay.readings):
        val = f"(int)x{k}[i]" if kind == "bool" else f"x{k}[i]"
        lines.append(f"        r.{cf} = {val}; r.{cf}_ok = (int)p{k}[i];")
    for _, cf, _, _, empty in lay.collections:
        lines.append(f"        r.{cf}.n = 0; r.{cf}.ok = {1 if empty else 0};")
    if lay.timed:
        lines.append("        r.t = 0.0; r.t_ok = 1;")
    lines += [f"        {n}_init(&m);",
              f"        e = {n}_lean(&r, request, &m, &behaviour[i], &margins[i], &bad[i], rows);",
              "        if (e != 0) { return e; }",
              "    }", "    return 0;", "}", "",
              "/* codes[i]: the index of string i (UCS4, `width` code points) among `values` (count\n"
              "   strings of `width` code points, zero padded as numpy pads), or -1 */",
              f"void {n}_enum_codes(int rows, const unsigned int *s, int width, const unsigned int *values, "
              "int count, int vwidth, int *codes)", "{", "    int i, j, c;", "    (void)vwidth;",
              "    for (i = 0; i < rows; i++) {", "        const unsigned int *x = s + (long)i * width;",
              "        codes[i] = -1;", "        for (j = 0; j < count; j++) {",
              "            const unsigned int *y = values + (long)j * width;",
              "            for (c = 0; c < width && x[c] == y[c]; c++) { }",
              "            if (c == width) { codes[i] = j; break; }", "        }", "    }", "}", ""]
    return "\n".join(lines)


__all__ = ["columns_source"]
