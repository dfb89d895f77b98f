"""The binding's fast path: a CPython extension module (generated per envelope, built with
the controller where Python's headers are present) that reads a state dict straight into
the C readings struct, steps, and returns the decision's Python values, with the Python
runtime's type rules (runtime.py _valid_code and the member reader _R<k>). Anything it
does not read as the runtime does without help (a numpy scalar, an unknown key, a member
key that names no field) returns None: the ctypes path then reads the state in Python."""
from __future__ import annotations

from .generate import Layout

_RD = {"real": "rd_real", "int": "rd_int", "bool": "rd_bool", "enum": "rd_enum"}

_HELPERS = r"""
#define TWO53 9007199254740992LL
#define TWO62 4611686018427387904LL

static int plainbad(PyObject *v)
{
    /* a value of a plain type that no reading of this kind accepts */
    return v == Py_None || PyUnicode_CheckExact(v) || PyList_CheckExact(v) || PyBool_Check(v)
        || PyFloat_CheckExact(v) || PyLong_CheckExact(v);
}

static int rd_real(PyObject *v, double *x, int *ok)
{
    int of = 0;
    long long k;
    *x = 0.0; *ok = 0;
    if (v == NULL) { return 1; }
    if (PyFloat_CheckExact(v)) { *x = PyFloat_AS_DOUBLE(v); *ok = 1; return 1; }
    if (PyLong_CheckExact(v)) {
        k = PyLong_AsLongLongAndOverflow(v, &of);
        if (of != 0 || (k == -1 && PyErr_Occurred())) { PyErr_Clear(); return 0; }
        if (k > TWO53 || k < -TWO53) { return 0; }
        *x = (double)k; *ok = 1; return 1;
    }
    return plainbad(v);
}

static int rd_int(PyObject *v, long long *x, int *ok)
{
    int of = 0;
    long long k;
    double f;
    *x = 0; *ok = 0;
    if (v == NULL || PyBool_Check(v)) { return 1; }
    if (PyLong_CheckExact(v)) {
        k = PyLong_AsLongLongAndOverflow(v, &of);
        if (k == -1 && PyErr_Occurred()) { PyErr_Clear(); return 0; }
        if (of != 0 || k > TWO62 || k < -TWO62) { return 1; }     /* beyond every int range */
        *x = k; *ok = 1; return 1;
    }
    if (PyFloat_CheckExact(v)) {
        f = PyFloat_AS_DOUBLE(v);
        if (!(f == floor(f)) || !(f < 4.0e18 && f > -4.0e18)) { return 1; }
        *x = (long long)f; *ok = 1; return 1;
    }
    return plainbad(v);
}

static int rd_bool(PyObject *v, int *x, int *ok)
{
    *x = 0; *ok = 0;
    if (v == NULL) { return 1; }
    if (v == Py_True) { *x = 1; *ok = 1; return 1; }
    if (v == Py_False) { *ok = 1; return 1; }
    return plainbad(v);
}

static int rd_enum(PyObject *v, PyObject *values, int *x, int *ok)
{
    PyObject *i;
    *x = 0; *ok = 0;
    if (v == NULL) { return 1; }
    if (PyUnicode_CheckExact(v)) {
        i = PyDict_GetItemWithError(values, v);
        if (i == NULL) { if (PyErr_Occurred()) { PyErr_Clear(); return 0; } return 1; }
        *x = (int)PyLong_AsLong(i); *ok = 1; return 1;
    }
    return plainbad(v);
}
"""


def pyext_source(lay: Layout, original, module: str) -> str:
    """C source of the extension module `module` (needs Python.h)."""
    n = lay.name
    keys = [v for v, _, _ in lay.readings] + [c for c, *_ in lay.collections] + (["t"] if lay.timed else [])
    fkeys: list[str] = []
    for c, _, _, fs, _ in lay.collections:
        fkeys += [f for f, _, _ in fs]
    enums = [(v, original.variables[v].type.values) for v, kind, _ in lay.readings if kind == "enum"]
    fenums = []
    for c, _, _, fs, _ in lay.collections:
        fenums += [(f"{c}.{f}", original.collections[c].fields[f].type.values) for f, kind, _ in fs if kind == "enum"]
    allenums = enums + fenums
    eidx = {name: i for i, (name, _) in enumerate(allenums)}
    nk, nf, ne = len(keys), len(fkeys), len(allenums)
    ncells = len(lay.cells)
    out = ["#define PY_SSIZE_T_CLEAN", "#include <Python.h>", "#include <math.h>", f'#include "{n}.h"', "",
           f"static PyObject *KEY[{max(1, nk)}];", f"static PyObject *FKEY[{max(1, nf)}];",
           f"static PyObject *ENUM[{max(1, ne)}];", "static PyObject *KSET[8];",
           "static PyObject *IDKEY, *NAMES, *IDS, *CHECKED, *IDS_OK, *CELLS;", _HELPERS]
    out += ["static PyObject *tick(PyObject *self, PyObject *args)", "{",
            "    PyObject *s, *mobj, *v, *ws, *m, *ids, *okv, *res, *t1, *t2, *t3, *t4, *t5, *t6;",
            "    Py_buffer mb;", f"    {n}_readings r;", f"    {n}_decision d;",
            "    int request, first, e, k, found = 0, okl;", "    Py_ssize_t i, len, pos;",
            "    (void)self;",
            "    if (!PyArg_ParseTuple(args, \"OiOi\", &s, &request, &mobj, &first)) { return NULL; }",
            "    if (!PyDict_CheckExact(s)) { Py_RETURN_NONE; }"]
    j = 0
    for i, (v, kind, cf) in enumerate(lay.readings):
        out.append(f"    v = PyDict_GetItemWithError(s, KEY[{i}]); if (v != NULL) {{ found++; }}")
        out.append("    if (PyErr_Occurred()) { return NULL; }")
        if kind == "enum":
            call = f"rd_enum(v, ENUM[{eidx[v]}], &r.{cf}, &r.{cf}_ok)"
        else:
            call = f"{_RD[kind]}(v, &r.{cf}, &r.{cf}_ok)"
        out.append(f"    if (!{call}) {{ Py_RETURN_NONE; }}")
    fbase = 0
    for k, (c, cf, mx, fs, empty) in enumerate(lay.collections):
        ki = len(lay.readings) + k
        out += [f"    ws = PyDict_GetItemWithError(s, KEY[{ki}]);", "    if (PyErr_Occurred()) { return NULL; }",
                f"    r.{cf}.n = 0; r.{cf}.ok = {1 if empty else 0};",
                "    if (ws != NULL) {", "        found++;",
                "        if (!PyList_CheckExact(ws)) {",
                f"            if (!plainbad(ws)) {{ Py_RETURN_NONE; }}", f"            r.{cf}.ok = 0;",
                f"        }} else if (PyList_GET_SIZE(ws) > {mx}) {{", f"            r.{cf}.ok = 0;",
                "        } else {", "            okl = 1; ids = NULL;", "            len = PyList_GET_SIZE(ws);",
                "            for (i = 0; i < len; i++) {", "                m = PyList_GET_ITEM(ws, i);",
                "                if (!PyDict_CheckExact(m)) {",
                "                    if (!plainbad(m)) { Py_XDECREF(ids); Py_RETURN_NONE; }",
                "                    okl = 0; break;", "                }",
                "                pos = 0;", "                {", "                    PyObject *kk, *vv;",
                "                    while (PyDict_Next(m, &pos, &kk, &vv)) {",
                f"                        int c = PySet_Contains(KSET[{k}], kk);",
                "                        if (c != 1) { PyErr_Clear(); Py_XDECREF(ids); Py_RETURN_NONE; }",
                "                    }", "                }",
                "                v = PyDict_GetItemWithError(m, IDKEY);",
                "                if (v != NULL) {",
                "                    if (ids == NULL) { ids = PyList_New(0); if (ids == NULL) { return NULL; } }",
                "                    if (PyList_Append(ids, v) != 0) { Py_DECREF(ids); return NULL; }",
                "                }"]
        for j, (f, kind, ff) in enumerate(fs):
            out.append(f"                v = PyDict_GetItemWithError(m, FKEY[{fbase + j}]);")
            if kind == "enum":
                call = f"rd_enum(v, ENUM[{eidx[f'{c}.{f}']}], &r.{cf}.{ff}[i], &r.{cf}.{ff}_ok[i])"
            else:
                call = f"{_RD[kind]}(v, &r.{cf}.{ff}[i], &r.{cf}.{ff}_ok[i])"
            out.append(f"                if (!{call}) {{ Py_XDECREF(ids); Py_RETURN_NONE; }}")
        out += ["            }",
                "            if (okl && ids != NULL) {",
                "                okv = PyObject_CallOneArg(IDS_OK, ids);",
                "                if (okv == NULL) { Py_DECREF(ids); return NULL; }",
                "                okl = PyObject_IsTrue(okv); Py_DECREF(okv);",
                "            }", "            Py_XDECREF(ids);",
                f"            r.{cf}.ok = okl == 1; r.{cf}.n = okl == 1 ? (int)len : 0;", "        }", "    }"]
        fbase += len(fs)
    if lay.timed:
        out += [f"    v = PyDict_GetItemWithError(s, KEY[{nk - 1}]); if (v != NULL) {{ found++; }}",
                "    if (PyErr_Occurred()) { return NULL; }",
                "    if (v == NULL && first) { r.t = 0.0; r.t_ok = 1; }",
                "    else if (!rd_real(v, &r.t, &r.t_ok)) { Py_RETURN_NONE; }"]
    out += ["    if (found != PyDict_GET_SIZE(s)) { Py_RETURN_NONE; }",
            "    if (PyObject_GetBuffer(mobj, &mb, PyBUF_WRITABLE) != 0) { return NULL; }",
            f"    if (mb.len < (Py_ssize_t)sizeof({n}_memory)) {{ PyBuffer_Release(&mb); "
            "PyErr_SetString(PyExc_ValueError, \"memory buffer too small\"); return NULL; }",
            f"    e = {n}_step(&r, request, ({n}_memory *)mb.buf, &d);"]
    # next memory tuple
    out += [f"    t6 = PyTuple_New({ncells});", "    if (t6 == NULL) { PyBuffer_Release(&mb); return NULL; }"]
    for j2, (cname, kind, cf) in enumerate(lay.cells):
        mem = f"(({n}_memory *)mb.buf)->{cf}"
        if kind == "bool":
            val = f"PyBool_FromLong({mem})"
        elif kind == "real":
            val = f"PyFloat_FromDouble({mem})"
        else:
            val = f"PySequence_GetItem(PyTuple_GET_ITEM(CELLS, {j2}), {mem})"
        out.append(f"    v = {val}; if (v == NULL) {{ Py_DECREF(t6); PyBuffer_Release(&mb); return NULL; }} "
                   f"PyTuple_SET_ITEM(t6, {j2}, v);")
    nc = len(lay.constraints)
    out += ["    PyBuffer_Release(&mb);",
            "    if (e != 0) { Py_DECREF(t6); PyErr_Format(PyExc_ValueError, \"native step: error %d\", e); return NULL; }",
            f"    t1 = PyTuple_New({nc}); t2 = PyTuple_New(d.n_active); t3 = PyTuple_New(d.n_binding);",
            "    t4 = d.n_bad ? PyTuple_New(d.n_bad) : (Py_INCREF(Py_None), Py_None);",
            "    if (t1 == NULL || t2 == NULL || t3 == NULL || t4 == NULL) { Py_XDECREF(t1); Py_XDECREF(t2); "
            "Py_XDECREF(t3); Py_XDECREF(t4); Py_DECREF(t6); return NULL; }",
            f"    for (k = 0; k < {nc}; k++) {{ v = PyFloat_FromDouble(d.margin_lo[k]); if (v == NULL) {{ goto fail; }} "
            "PyTuple_SET_ITEM(t1, k, v); }",
            "    for (k = 0; k < d.n_active; k++) { v = PyTuple_GET_ITEM(IDS, d.active[k]); Py_INCREF(v); PyTuple_SET_ITEM(t2, k, v); }",
            "    for (k = 0; k < d.n_binding; k++) { v = PyTuple_GET_ITEM(IDS, d.binding[k]); Py_INCREF(v); PyTuple_SET_ITEM(t3, k, v); }",
            "    for (k = 0; k < d.n_bad; k++) { v = PyTuple_GET_ITEM(CHECKED, d.bad[k]); Py_INCREF(v); PyTuple_SET_ITEM(t4, k, v); }",
            "    t5 = PyTuple_GET_ITEM(NAMES, d.behaviour); Py_INCREF(t5);",
            "    res = Py_BuildValue(\"(NNNNNNN)\", t5, t2, t3, t1, t4, PyBool_FromLong(d.okt), t6);",
            "    return res;",
            "fail:", "    Py_DECREF(t1); Py_DECREF(t2); Py_DECREF(t3); Py_DECREF(t4); Py_DECREF(t6);", "    return NULL;",
            "}", ""]
    # setup: keys, enums, names...
    out += ["static PyObject *setup(PyObject *self, PyObject *args)", "{",
            "    PyObject *keys, *fkeys, *enums, *ksets; Py_ssize_t i;", "    (void)self;",
            "    if (!PyArg_ParseTuple(args, \"OOOOOOOOOO\", &keys, &fkeys, &enums, &ksets, &IDKEY, &NAMES, &IDS, "
            "&CHECKED, &IDS_OK, &CELLS)) { return NULL; }",
            "    Py_INCREF(IDKEY); Py_INCREF(NAMES); Py_INCREF(IDS); Py_INCREF(CHECKED); Py_INCREF(IDS_OK); Py_INCREF(CELLS);",
            f"    for (i = 0; i < {nk}; i++) {{ KEY[i] = PyTuple_GET_ITEM(keys, i); Py_INCREF(KEY[i]); }}",
            f"    for (i = 0; i < {nf}; i++) {{ FKEY[i] = PyTuple_GET_ITEM(fkeys, i); Py_INCREF(FKEY[i]); }}",
            f"    for (i = 0; i < {ne}; i++) {{ ENUM[i] = PyTuple_GET_ITEM(enums, i); Py_INCREF(ENUM[i]); }}",
            f"    for (i = 0; i < {len(lay.collections)}; i++) {{ KSET[i] = PyTuple_GET_ITEM(ksets, i); Py_INCREF(KSET[i]); }}",
            "    Py_RETURN_NONE;", "}", "",
            "static PyMethodDef METHODS[] = {", "    {\"tick\", tick, METH_VARARGS, \"one tick\"},",
            "    {\"setup\", setup, METH_VARARGS, \"the names\"},", "    {NULL, NULL, 0, NULL}", "};",
            f"static struct PyModuleDef MODULE = {{PyModuleDef_HEAD_INIT, \"{module}\", NULL, -1, METHODS, NULL, NULL, NULL, NULL}};",
            f"PyMODINIT_FUNC PyInit_{module}(void) {{ return PyModule_Create(&MODULE); }}", ""]
    if len(lay.collections) > 8:
        raise ValueError("more than 8 collections")
    return "\n".join(out)


def setup_args(lay: Layout, original, temporal) -> tuple:
    """The arguments of the module's setup(): the Python objects it reads states with."""
    from ..backends.runtime import _ids_ok
    keys = tuple([v for v, _, _ in lay.readings] + [c for c, *_ in lay.collections] + (["t"] if lay.timed else []))
    fkeys, ksets = [], []
    for c, _, _, fs, _ in lay.collections:
        fkeys += [f for f, _, _ in fs]
        ksets.append(frozenset(f for f, _, _ in fs) | {"id"})
    enums = [{x: i for i, x in enumerate(original.variables[v].type.values)}
             for v, kind, _ in lay.readings if kind == "enum"]
    for c, _, _, fs, _ in lay.collections:
        enums += [{x: i for i, x in enumerate(original.collections[c].fields[f].type.values)}
                  for f, kind, _ in fs if kind == "enum"]
    cells = tuple(tuple(c.type.values) if c.type.kind == "enum" else () for c in temporal.cells) \
        if temporal is not None else ()
    return (keys, tuple(fkeys), tuple(enums), tuple(ksets), "id", tuple(lay.behaviours),
            tuple(lay.constraints), tuple(lay.checked), _ids_ok, cells)


__all__ = ["pyext_source", "setup_args"]
