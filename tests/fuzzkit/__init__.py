"""The fuzz kit shared by tests/test_fuzz_*.py and benchmarks/fuzz.py: an independent oracle
of envelope semantics, spec mutants and resource bombs, reading generators, trace mutants,
and the classification of outcomes (clean / traceback / hang / unsafe)."""
