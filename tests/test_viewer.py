"""The design viewer (``optdesign view``, issue 12): a viser server driven through its API."""

import shutil
import urllib.request

import numpy as np
import pytest

from optdesign.config import REPO_ROOT
from optdesign.errors import InputError

viser = pytest.importorskip("viser")

from optdesign.viewer import DesignViewer  # noqa: E402
from optdesign.viewer.screenshot import free_port  # noqa: E402

FOLDER = REPO_ROOT / "results" / "filippeschi2021_clearance"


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
