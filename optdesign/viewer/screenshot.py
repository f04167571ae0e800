"""A screenshot of the design viewer by headless Chromium.

Serves the viewer on a free localhost port, puts the robot at a target, and lets Chromium
with software WebGL (swiftshader) render the page into a PNG.
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

from optdesign.errors import OptdesignError


def chromium() -> str | None:
    """The Chromium executable, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class ChromiumTimeout(OptdesignError):
    """Chromium did not finish within the time allowed."""


def screenshot(results_dir: str | Path, robot_name: str, out: str | Path,
               target: str | None = None, size: tuple[int, int] = (1280, 800),
               budget_ms: int = 60000, timeout: float = 300.0) -> Path:
    """Write a PNG of the viewer showing ``robot_name`` at ``target`` (default: the first).

    Args:
        results_dir: A study's results folder.
        robot_name: The record to show.
        out: The PNG to write.
        target: Target shown (default: the first stored).
        size: Window size [px].
        budget_ms: Chromium's virtual time budget for the page to load and render [ms]; on
            a busy 2-core machine software WebGL takes over 15 s to draw the robot's meshes.
        timeout: Wall-time limit of the Chromium process [s].

    Raises:
        OptdesignError: No Chromium, or Chromium failed; :class:`ChromiumTimeout` when it
            did not finish in ``timeout``.
    """
    import viser

    from optdesign.viewer import DesignViewer

    exe = chromium()
    if exe is None:
        raise OptdesignError("no Chromium for the screenshot (apt-get install chromium)")
    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    profile = None
    try:
        viewer = DesignViewer(results_dir, robot_name, server)
        if target is not None:
            viewer.select(target)
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        profile = tempfile.mkdtemp(prefix="optdesign-chromium-")
        cmd = [exe, "--headless=new", "--no-sandbox", "--use-gl=swiftshader",
               "--enable-unsafe-swiftshader", "--disable-dev-shm-usage", "--no-first-run",
               f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
               f"--virtual-time-budget={budget_ms}", f"--screenshot={out.resolve()}",
               f"http://127.0.0.1:{port}/"]
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise ChromiumTimeout(f"Chromium did not finish the screenshot in {timeout:g} s "
                                  "(software WebGL on a busy machine)") from None
        if r.returncode != 0 or not out.exists():
            raise OptdesignError(f"Chromium failed ({r.returncode}): {r.stderr[-500:]}")
        return out
    finally:
        server.stop()
        if profile is not None:
            shutil.rmtree(profile, ignore_errors=True)
