"""Viewer command: ``view`` (the stored optimum in the browser, viser)."""

from __future__ import annotations

import argparse

from optdesign.cli.arguments import Command, add_results_dir

#: The TCP ports a server may listen on.
PORTS = (1, 65535)


def port_number(text: str) -> int:
    """``text`` as a TCP port in :data:`PORTS` (an ``argparse`` type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not PORTS[0] <= value <= PORTS[1]:
        raise argparse.ArgumentTypeError(f"expected a port in [{PORTS[0]}, {PORTS[1]}], "
                                         f"got {value}")
    return value


def check_address(host: str, port: int) -> None:
    """That ``host`` is an address of this machine and ``port`` is free on it (a bind test).

    The test binds a socket as the server will (``SO_REUSEADDR``, so a port left in
    TIME_WAIT counts as free) and closes it at once.

    Raises:
        InputError: ``host`` does not resolve or is not this machine's, ``port`` is in use
            or needs privileges.
    """
    import errno
    import socket

    from optdesign.errors import InputError

    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port,
                                                             type=socket.SOCK_STREAM)[0]
    except (socket.gaierror, UnicodeError, ValueError) as exc:
        raise InputError(f"--host {host!r}: not a host name or address ({exc})") from None
    with socket.socket(family, kind, proto) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(address)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise InputError(f"--port {port}: in use on {host} by another program (choose "
                                 "another --port)") from None
            if exc.errno == errno.EADDRNOTAVAIL:
                raise InputError(f"--host {host!r}: not an address of this machine") from None
            if exc.errno == errno.EACCES:
                raise InputError(f"--port {port}: not allowed on {host} without privileges "
                                 f"(choose a port above 1023)") from None
            raise InputError(f"--host {host!r} --port {port}: cannot listen there "
                             f"({exc.strerror})") from None


def _view_args(p: argparse.ArgumentParser) -> None:
    add_results_dir(p, "folder with the study's <robot>.json records")
    p.add_argument("--robot", help="the record to show (ur5, ur5p1, panda, …; default: the "
                   "folder's first robot record)")
    p.add_argument("--port", type=port_number, default=8080,
                   help=f"port in [{PORTS[0]}, {PORTS[1]}], free (default 8080)")
    p.add_argument("--host", default="127.0.0.1",
                   help="interface to bind, an address of this machine (default 127.0.0.1: "
                        "this machine only)")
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
    if not isinstance(order, list):
        order = []
    return next((r for r in order if isinstance(r, str) and r in have), have[0])


def _view(args) -> int:
    import viser

    from optdesign.errors import InputError
    from optdesign.viewer import DesignViewer

    if not args.screenshot:
        check_address(args.host, args.port)  # before anything is loaded or printed
    if args.robot is None:
        args.robot = _default_robot(args.results_dir)
        print(f"showing {args.robot} (--robot to choose another record)")
    if args.screenshot:
        from optdesign.viewer.screenshot import screenshot

        print(f"wrote {screenshot(args.results_dir, args.robot, args.screenshot, args.target)}")
        return 0
    server = viser.ViserServer(host=args.host, port=args.port, verbose=False)
    if server.get_port() != args.port:  # taken between the check and the server's bind
        server.stop()
        raise InputError(f"--port {args.port}: in use on {args.host} by another program "
                         "(choose another --port)")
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
