"""Outer optimisation: MultiStart of local solvers (nested) and the lifted NLP."""
