"""Verification engines: `check` (consistency findings), `units` (unit inference and the
units of margins), `prove` (obligations discharged by z3 and cvc5 from SMT-LIB text),
`certificate` (proofs/), `locate` and `sarif` (where findings are, for editors and CI).

Import the engines from their modules (`from certexplain.verify.check import check`):
this package imports nothing, so that the controller can use `verify.units` without
loading the solvers."""
