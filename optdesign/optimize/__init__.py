"""Outer optimisation: MultiStart (nested), the lifted NLP, basin hopping, and executors."""
