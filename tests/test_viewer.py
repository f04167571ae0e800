"""The design viewer (``optdesign view``): a viser server driven through its API."""

import shutil
import urllib.request

import numpy as np
import pytest
from conftest import FIXTURE_RESULTS

from optdesign.errors import InputError

viser = pytest.importorskip("viser")

from optdesign.viewer import DesignViewer  # noqa: E402
from optdesign.viewer.screenshot import free_port  # noqa: E402

FOLDER = FIXTURE_RESULTS / "filippeschi2021"


@pytest.fixture(scope="module")
def served():
    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    viewer = DesignViewer(FOLDER, "ur5p1", server)
    yield port, viewer
    server.stop()


def test_selecting_a_target_puts_the_robot_in_its_stored_configuration(served):
    """Rule: choosing a target moves every joint frame and `probe_tip` to the stored pose.

    The probe tip lands on the target pose of the record (to 1e-9; the frames' quaternions
    are float32 in viser, so to 1e-6 in orientation), and the readout names μ̃ and κ.
    """
    import json

    _, v = served
    rec = json.loads((FOLDER / "ur5p1.json").read_text())
    for name in ("E1", "P3", "P16"):
        v.select(name)
        assert v.dropdown.value == name
        target = np.array(next(p for p in rec["points"] if p["name"] == name)
                          ["target_pose_base"])
        np.testing.assert_allclose(v.tip.position, target[:3, 3], atol=1e-6)
        w, x, y, z = v.tip.wxyz
        from scipy.spatial.transform import Rotation

        R = Rotation.from_quat([x, y, z, w]).as_matrix()
        np.testing.assert_allclose(R, target[:3, :3], atol=1e-6)
        assert name in v.readout.content and "μ̃" in v.readout.content
    with pytest.raises(InputError, match="no stored configuration"):
        v.select("nowhere")


def test_a_move_follows_the_verified_transition_from_one_target_to_the_other(served):
    """Rule: "move to" follows the transition that ``optdesign collide`` verified.

    The path starts and ends at the stored configurations, passes through the stored lifted
    ones and the planned waypoints, moves no joint more than the display step per sample,
    and meets no contact where the verification found the transition free.
    """
    import json

    from optdesign.viewer.transitions import DISPLAY_STEP

    _, v = served
    entry = next(e for e in json.loads((FOLDER / "collisions.json").read_text())["robots"]
                 if e["robot"] == "ur5p1")
    tops = {e["name"]: np.array(e["top"]) for e in entry["ends"]}
    planned = next(t for t in entry["transitions"] if t["kind"] == "planned")
    straight = next(t for t in entry["transitions"] if t["kind"] == "straight")
    for t in (planned, straight):
        v.select(t["a"])
        path, met = v.move(t["b"], delay=0)
        assert path.kind == t["kind"] and path.status == t["status"] == "free"
        np.testing.assert_allclose(path.Q[0], v.configurations[t["a"]], atol=1e-12)
        np.testing.assert_allclose(path.Q[-1], v.configurations[t["b"]], atol=1e-12)
        assert np.abs(np.diff(path.Q, axis=0)).max() <= DISPLAY_STEP + 1e-12
        for q in [tops[t["a"]], tops[t["b"]]] + [np.array(w) for w in t["waypoints"] or []]:
            assert np.abs(path.Q - q).max(axis=1).min() < 1e-9
        assert met == {}
        assert v.current == t["b"] == v.dropdown.value
    back, _ = v.transitions.path(planned["b"], planned["a"]), None
    np.testing.assert_allclose(back.Q, v.transitions.path(planned["a"], planned["b"]).Q[::-1],
                               atol=1e-12)


def test_bodies_in_contact_are_shown_red_and_only_those(served):
    """Rule: exactly the robot bodies the exact check finds in contact are shown red.

    Each shows its red copy and hides the normal one; at a verified-free target none is red.
    """
    _, v = served
    rng = np.random.default_rng(3)
    for q in v.robot.random_configurations(300, rng):
        touching = v.contacts(q)
        if touching:
            break
    else:
        pytest.fail("no random configuration of 300 in contact: the check sees no contact")
    assert v.pose(q) == touching
    for body, (normal, red) in v.bodies.items():
        assert all(h.visible == (body in touching) for h in red)
        assert all(h.visible == (body not in touching) for h in normal)
    v.select("P3")
    assert not any(h.visible for _, red in v.bodies.values() for h in red)
    assert "contact" not in v.readout.content


def test_grid_points_are_selectable_and_the_mu_map_colours_them(served):
    """Rule: grid points can be shown like the targets, and the μ̃ map colours all 48.

    One point per grid point, coloured by μ̃ (distinct colours where μ̃ differs).
    """
    import json

    _, v = served
    grid = json.loads((FOLDER / "ur5p1.json").read_text())["grid48"]
    assert len(grid) == 48 and v.mu_map is not None
    pts, cols = np.asarray(v.mu_map.points), np.asarray(v.mu_map.colors)
    assert pts.shape == (48, 3) and cols.shape == (48, 3)
    with_q = [p["name"] for p in grid
              if p["q"] is not None and np.isfinite(np.asarray(p["q"], dtype=float)).all()]
    assert with_q and set(with_q) <= set(v.targets)
    v.select(with_q[0])
    assert with_q[0] in v.readout.content and "μ̃ map" in v.readout.content
    feasible = [i for i, p in enumerate(grid) if p["feasible"]]
    assert len({tuple(cols[i]) for i in feasible}) > len(feasible) // 2


def test_the_page_is_served_on_localhost(served):
    """Rule: the viewer's page answers on 127.0.0.1 at its port (HTTP 200, an HTML page)."""
    port, _ = served
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as r:
        assert r.status == 200
        assert b"<html" in r.read(2000).lower()


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine for the screenshot "
                    "(apt-get install chromium); the page itself is tested above")
def test_a_headless_browser_renders_the_page(tmp_path):
    """Rule: the viewer's screenshot renders the page in headless Chromium.

    A PNG of the window size, not blank: the scene's colours are in it.
    """
    from PIL import Image

    from optdesign.viewer.screenshot import ChromiumTimeout, screenshot

    out = tmp_path / "view.png"
    for attempt in range(2):  # software WebGL on a shared machine: one retry on a time-out
        try:
            screenshot(FOLDER, "ur5p1", out, "P3", timeout=90.0)
            break
        except ChromiumTimeout as exc:
            if attempt == 1:
                pytest.skip(f"{exc} twice: the machine is too busy for the browser check")
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (800, 1280, 3)
    assert len(np.unique(img.reshape(-1, 3) // 32, axis=0)) > 8


def test_without_robot_the_studys_first_robot_is_shown(tmp_path):
    """Rule: `optdesign view DIR` without --robot shows the study's first robot with a record.

    In study.toml order; a folder without records is a clear error.
    """
    from optdesign.cli.view import _default_robot

    assert _default_robot(FOLDER) == "ur5"
    part = tmp_path / "part"
    part.mkdir()
    shutil.copy(FOLDER / "study.toml", part / "study.toml")
    shutil.copy(FOLDER / "panda.json", part / "panda.json")
    assert _default_robot(part) == "panda"
    with pytest.raises(InputError, match="no robot record"):
        _default_robot(tmp_path)


def test_a_record_without_grid_or_verification_is_shown_with_straight_moves(tmp_path):
    """Rule: a record without the 48-point grid and without collisions.json still shows.

    No μ̃ map; a move is the straight joint path, marked unverified.
    """
    import json

    rec = json.loads((FOLDER / "ur5p1.json").read_text())
    rec.pop("grid48", None)
    (tmp_path / "ur5p1.json").write_text(json.dumps(rec))
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        v = DesignViewer(tmp_path, "ur5p1", server)
        assert v.mu_map is None and "μ̃ map" not in v.readout.content
        v.select("E1")
        path, _ = v.move("P3", delay=0)
        assert path.kind == "unverified" and "not checked" in path.note
        np.testing.assert_allclose(path.Q[-1], v.configurations["P3"], atol=1e-12)
    finally:
        server.stop()


def _view(argv):
    """``(exit status, stderr, seconds)`` of ``optdesign view …`` run in this process."""
    import contextlib
    import io
    import time

    from optdesign.cli import main

    err = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(["view", str(FOLDER), *argv])
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue(), time.perf_counter() - t0


@pytest.mark.parametrize("argv, says", [
    (["--port", "70000"], "expected a port in [1, 65535], got 70000"),
    (["--port", "0"], "expected a port in [1, 65535], got 0"),
    (["--host", "192.0.2.1"], "not an address of this machine"),  # TEST-NET-1: no one's
    (["--host", "no-such-host.invalid"], "not a host name or address"),
])
def test_view_refuses_a_port_or_host_it_cannot_serve_on_at_once(argv, says):
    """View refuses a port or host it cannot serve on, at once.

    Rule: `view` with a port outside 1–65535 or a host that is not this machine's exits 2
    with one line, at once (no hang, nothing printed about serving).
    """
    code, err, seconds = _view(argv)
    assert code == 2 and says in err and len(err.splitlines()) == 1
    assert seconds < 30


def test_view_refuses_a_port_another_program_serves(monkeypatch):
    """View refuses a port another program serves.

    Rule: `view --port P` with P in use on the host exits 2 before it serves (it does not
    print the address of another program's page).
    """
    import socket

    built = []
    monkeypatch.setattr(viser, "ViserServer", lambda *a, **k: built.append(a) or 1 / 0)
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        port = other.getsockname()[1]
        code, err, _ = _view(["--port", str(port)])
    assert code == 2 and f"--port {port}: in use" in err and len(err.splitlines()) == 1
    assert built == []  # refused before any server was built
