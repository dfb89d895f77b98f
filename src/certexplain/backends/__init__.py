"""Backends: each translates the (lowered) IR for one consumer, operator by operator.

  runtime   generated straight-line Python, per tick        (compile_envelope, compile_expr)
  batch     generated straight-line numpy over columns      (BatchEvaluator)
  exact     exact rational evaluation at one state          (holds_exactly, value)
  z3        z3 terms, and models decoded back to states     (Z3Translator)
  smtlib    SMT-LIB2 text that z3 and cvc5 both parse       (Script)
  casadi    casadi SX expressions for IPOPT                 (CasadiTranslator)
  highs     linear rows for the HiGHS MILP solver           (MilpTranslator)

Import the module you need (`from certexplain.backends.z3backend import Z3Translator`);
the per-tick path imports only `runtime`, so z3, casadi and highspy load on first use."""
