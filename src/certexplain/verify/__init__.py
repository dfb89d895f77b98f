"""Verification engines: `check` (consistency findings), `prove` (obligations discharged by
z3 and cvc5 from SMT-LIB text), `certificate` (proofs/), `locate` and `sarif` (where
findings are, for editors and CI). Unit inference lives in `certexplain.units`.

Import the engines from their modules (`from certexplain.verify.check import check`):
this package imports nothing, so that importing it loads no solver."""
