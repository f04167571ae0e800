"""A study: its settings file, the nested evaluator, the run pipeline and its results."""
