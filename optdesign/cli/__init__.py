"""Command-line interface: ``optdesign <command> …``, one module per command group.

* :mod:`.app` — the parser and :func:`main` (the console script, ``python -m optdesign``);
* :mod:`.arguments` — the options shared by several commands, defined once;
* :mod:`.models` — ``robots``, ``kappa``, ``patient``;
* :mod:`.study` — ``run``, ``evaluate``, ``check``, ``sensitivity``, ``clearance``;
* :mod:`.collide` — ``collide``;
* :mod:`.bench` — ``bench NAME`` (dispatches to :mod:`optdesign.bench`).

The commands parse their arguments and call the library; the work is done in the library
(the study pipeline is :mod:`optdesign.study.pipeline`).
"""

from optdesign.cli.app import build_parser, main

__all__ = ["build_parser", "main"]
