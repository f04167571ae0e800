"""Viewer command: ``view`` (the stored optimum in the browser, viser)."""

from __future__ import annotations

import argparse

from optdesign.cli.arguments import Command, add_results_dir, positive_int


def _view_args(p: argparse.ArgumentParser) -> None:
    add_results_dir(p, "folder with the study's <robot>.json records")
    p.add_argument("--robot", help="the record to show (ur5, ur5p1, panda, …; default: the "
                   "folder's first robot record)")
    p.add_argument("--port", type=positive_int, default=8080, help="port (default 8080)")
    p.add_argument("--host", default="127.0.0.1",
                   help="interface to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--target", help="target shown first (default: the first stored)")
    p.add_argument("--screenshot", metavar="PNG",
                   help="write a headless-Chromium screenshot of the page and exit")


def _default_robot(results_dir) -> str:
    """The study's first robot with a record (its study.toml order), else the first record.

    Raises:
        InputError: The folder has no robot record.
    """
    import tomllib
    from pathlib import Path

    from optdesign.errors import InputError
    from optdesign.results_format import find_records

    paths, _ = find_records(results_dir)
    if not paths:
        raise InputError(f"{results_dir}: no robot record to show")
    have = [p.stem for p in paths]
    try:
        order = tomllib.loads((Path(results_dir) / "study.toml").read_text()).get("robots", [])
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        order = []
    return next((r for r in order if r in have), have[0])


def _view(args) -> int:
    import viser

    from optdesign.viewer import DesignViewer

    if args.robot is None:
        args.robot = _default_robot(args.results_dir)
        print(f"showing {args.robot} (--robot to choose another record)")
    if args.screenshot:
        from optdesign.viewer.screenshot import screenshot

        print(f"wrote {screenshot(args.results_dir, args.robot, args.screenshot, args.target)}")
        return 0
    server = viser.ViserServer(host=args.host, port=args.port)
    viewer = DesignViewer(args.results_dir, args.robot, server)
    if args.target:
        viewer.select(args.target)
    print(f"serving {args.robot} of {args.results_dir} on http://{args.host}:{args.port} "
          "(Ctrl-C to stop)")
    server.sleep_forever()
    return 0


COMMANDS = (
    Command("view", "show a stored optimum in the browser: patient, table, robot with meshes, "
            "a target chooser with μ̃ and κ (viser)", _view_args, _view),
)
