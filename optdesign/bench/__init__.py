"""Benchmarks (``optdesign bench NAME``): measured side by side with a reference, in one run.

Each benchmark is a module ``optdesign.bench.<name>`` exposing ``add_arguments(parser)`` and
``run(args) -> int``; it writes ``results/bench/<name>.md`` (and a ``.json`` of the raw
timings), quoting medians and ratios.
"""

BENCHMARKS = ("ik", "study", "collide", "evaluator", "robustness", "landscape", "sim",
              "sweep", "machine", "tradeoff")
