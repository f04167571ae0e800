"""Tests of the patient model and targets (paper 001 §3.1, §3.5–3.6, eqs. 10–12)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from optdesign.errors import ConfigError, InputError
from optdesign.patient import (
    Window,
    grid_targets,
    lambda_weights,
    load_patient,
    optimisation_targets,
    target_poses,
)
from optdesign.patient.plot import patient_table, plot_patient

P_S = np.array([0.55, 0.23, 0.11])  # a base placement inside the §4 bounds [m]


@pytest.fixture(scope="module")
def patient():
    return load_patient("average")


@pytest.fixture(scope="module")
def targets(patient):
    return optimisation_targets(patient, P_S)


@pytest.fixture(scope="module")
def grid(patient):
    return grid_targets(patient, P_S)


def _all_points(patient):
    return np.vstack([patient.window_positions, patient.p_points, patient.grid48])


# ------------------------------------------------------------------------- geometry


def test_all_points_lie_on_the_chest_surface(patient):
    """Every E, P and grid point satisfies x²/a² + (z+b)²/b² = 1 to 1e-12, upper half."""
    a, b = patient.semi_axis_lateral, patient.semi_axis_vertical
    pts = _all_points(patient)
    residual = (pts[:, 0] / a) ** 2 + ((pts[:, 2] + b) / b) ** 2 - 1.0
    assert np.max(np.abs(residual)) < 1e-12
    assert np.all(pts[:, 2] > -b)  # upper half of the cylinder
    assert np.all((pts[:, 1] >= patient.torso_y_range[0]) & (pts[:, 1] <= patient.torso_y_range[1]))


def test_top_line_passes_through_S_and_normal_is_outward_unit(patient):
    """S = (0, 0, 0) is on the surface; the normal is unit, +z at the top, radial."""
    assert patient.surface_z(0.0) == 0.0
    assert np.allclose(patient.surface_normal(0.0), [0.0, 0.0, 1.0])
    x = np.linspace(-0.2, 0.2, 9)
    n = patient.surface_normal(x)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    # The normal is perpendicular to the surface tangent (1, 0, dz/dx).
    h = 1e-6
    dzdx = (patient.surface_z(x + h) - patient.surface_z(x - h)) / (2 * h)
    assert np.allclose(n[:, 0] + n[:, 2] * dzdx, 0.0, atol=1e-8)
    assert np.all(n[:, 2] > 0)


def test_heart_is_inside_the_chest_at_the_stated_depth(patient):
    """H lies strictly inside the elliptic cylinder, 7 cm below the skin (Hwang 2017)."""
    h = patient.heart
    assert patient.contains(h)
    assert h[2] == pytest.approx(patient.surface_z(h[0]) - 0.07, abs=1e-15)
    assert np.allclose(h[:2], [0.05, -0.13])


def test_grids_have_16_and_48_points_numbered_head_to_feet_right_to_left(patient):
    """P1..P16 and G1..G48 are row-major: y decreasing by row, x increasing within a row."""
    for pts, (n_long, n_lat) in (
        (patient.p_points, patient.sample_grid_shape),
        (patient.grid48, patient.grid48_shape),
    ):
        rows = pts.reshape(n_long, n_lat, 3)
        assert np.all(np.diff(rows[:, :, 0], axis=1) > 0)  # right → left in each row
        assert np.all(np.diff(rows[:, 0, 1]) < 0)  # head → feet
        assert np.allclose(rows[:, :, 1], rows[:, :1, 1])  # one y per row
    assert patient.p_points.shape == (16, 3) and patient.grid48.shape == (48, 3)


def test_windows_are_E1_to_E5_with_unit_coronal_x_tilde(patient):
    """Windows E1..E5 in order, E5 subcostal; x̃ = (sin 30°h, cos 30°h, 0) is unit."""
    assert [w.id for w in patient.windows] == ["E1", "E2", "E3", "E4", "E5"]
    assert patient.windows[4].name == "subcostal"
    for w in patient.windows:
        h = np.radians(30 * w.clock)
        assert np.allclose(w.x_tilde, [np.sin(h), np.cos(h), 0.0])
    assert np.allclose(patient.window("E4").x_tilde, [1.0, 0.0, 0.0])  # 3 o'clock = left


def test_table_top_is_at_the_chest_lowest_line(patient):
    """The table top touches z = -2b and the table spans the torso."""
    t = patient.table
    assert t.top_z == pytest.approx(-2 * patient.semi_axis_vertical)
    centre, half = t.box()
    assert centre[2] + half[2] == pytest.approx(t.top_z)
    assert centre[1] + half[1] >= patient.torso_y_range[1]
    assert centre[1] - half[1] <= patient.torso_y_range[0]


# -------------------------------------------------------------------------- weights


def test_lambda_at_the_windows_equals_nu(targets):
    """λ(E_j) = ν exactly: 3 for E1..E4 and 1.5 for E5 (eq. 11 at d = 0)."""
    assert targets.names[:5] == ["E1", "E2", "E3", "E4", "E5"]
    assert np.all(targets.d[:5] == 0.0)
    assert list(targets.lam[:5]) == [3.0, 3.0, 3.0, 3.0, 1.5]
    assert targets.nearest_window[:5] == ["E1", "E2", "E3", "E4", "E5"]


def test_lambda_in_paper_range_and_matches_eq_11(targets, grid):
    """λ ∈ [0.3, 3] on the 21 points and the grid, and equals ν(1 − e^{−1/(20d)})."""
    for ts in (targets, grid):
        assert np.all((ts.lam >= 0.3) & (ts.lam <= 3.0))
        nu = np.where(np.array(ts.nearest_window) == "E5", 1.5, 3.0)
        pos = ts.d > 0
        expected = nu[pos] * (1 - np.exp(-1 / (20 * ts.d[pos])))
        assert np.allclose(ts.lam[pos], expected, rtol=1e-14)


def test_d_is_the_distance_to_the_nearest_window(patient, targets):
    """d_i = min_j ||P_i − E_j|| (eq. 10), and nearest_window names the argmin."""
    E = patient.window_positions
    D = np.linalg.norm(targets.positions_patient[:, None] - E[None], axis=2)
    assert np.allclose(targets.d, D.min(axis=1))
    assert targets.nearest_window == [f"E{j + 1}" for j in D.argmin(axis=1)]


def test_lambda_decreases_with_distance(patient):
    """For a fixed nearest window λ falls strictly as d grows; no warning at d = 0."""
    E4 = patient.window("E4")
    d = np.array([0.0, 1e-15, 0.01, 0.05, 0.1, 0.2, 0.4])
    pts = E4.position + d[:, None] * np.array([0.0, 0.0, 1.0])  # off the surface, radially
    with np.errstate(all="raise"):
        lam, dd, idx = lambda_weights(pts, [E4])
    assert np.allclose(dd, d)
    assert np.all(idx == 0)
    assert lam[0] == lam[1] == 3.0
    assert np.all(np.diff(lam[1:]) < 0)


def test_lambda_uses_nu_1_5_only_for_E5(patient):
    """ν = 1.5 iff the nearest window is E5 (eq. 11)."""
    e2, e5 = patient.window("E2"), patient.window("E5")
    p = np.array([e2.position + [0, 0, 0.02], e5.position + [0, 0, 0.02]])
    lam, _, idx = lambda_weights(p, [e2, e5])
    assert list(idx) == [0, 1]
    assert lam[0] == pytest.approx(2 * lam[1])


# ---------------------------------------------------------------------------- poses


def test_target_poses_are_rigid_transforms(targets, grid):
    """R is orthonormal with det 1 and the last row is (0, 0, 0, 1)."""
    for ts in (targets, grid):
        R = ts.poses[:, :3, :3]
        assert np.allclose(R.transpose(0, 2, 1) @ R, np.eye(3), atol=1e-12)
        assert np.allclose(np.linalg.det(R), 1.0, atol=1e-12)
        assert np.allclose(ts.poses[:, 3], [0.0, 0.0, 0.0, 1.0])


def test_translation_is_P_plus_p_s(targets):
    """The contact point C = P + p_s (eq. 12)."""
    assert np.allclose(targets.poses[:, :3, 3], targets.positions_patient + P_S, atol=1e-15)


def test_z_p_points_from_the_target_to_the_heart(patient, targets):
    """z_p is the unit vector from C − p_s towards H (eq. 12)."""
    v = patient.heart - (targets.poses[:, :3, 3] - P_S)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    assert np.allclose(targets.poses[:, :3, 2], v, atol=1e-12)
    assert np.all(targets.poses[:, 2, 2] < 0)  # the probe points into the chest


def test_x_p_is_x_tilde_projected_normal_to_z_p(patient, targets):
    """x_p ⟂ z_p, x_p lies in span(x̃, z_p) and has a positive x̃ component (eq. 12)."""
    X = np.array([patient.window(w).x_tilde for w in targets.nearest_window])
    x_p, z_p = targets.poses[:, :3, 0], targets.poses[:, :3, 2]
    assert np.allclose(np.sum(x_p * z_p, axis=1), 0.0, atol=1e-12)
    assert np.allclose(np.sum(x_p * np.cross(X, z_p), axis=1), 0.0, atol=1e-12)
    assert np.all(np.sum(x_p * X, axis=1) > 0)


def test_target_poses_reject_x_tilde_parallel_to_z_p():
    """x̃ ∥ z_p leaves x_p undefined: InputError."""
    with pytest.raises(InputError, match="parallel"):
        target_poses(np.zeros((1, 3)), np.array([0.0, 0.0, -0.1]), np.array([0, 0, 1.0]), P_S)


def test_target_poses_reject_a_point_at_the_heart():
    """P = H leaves z_p undefined: InputError."""
    with pytest.raises(InputError, match="heart"):
        target_poses(np.zeros((1, 3)), np.zeros(3), np.array([1.0, 0, 0]), P_S)


def test_target_set_order_and_names(targets, grid):
    """21 targets E1..E5, P1..P16; 48 grid targets G1..G48; p_s kept."""
    assert targets.names == [f"E{i}" for i in range(1, 6)] + [f"P{i}" for i in range(1, 17)]
    assert grid.names == [f"G{i}" for i in range(1, 49)]
    assert len(targets) == 21 and grid.poses.shape == (48, 4, 4)
    assert np.array_equal(targets.p_s, P_S)


# ---------------------------------------------------------------- malformed files


def _average_text() -> str:
    return (Path(load_patient().path)).read_text()


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad_patient.toml"
    p.write_text(text)
    return p


def _sub(text: str, pattern: str, repl: str) -> str:
    new, n = re.subn(pattern, repl, text, count=1, flags=re.MULTILINE)
    assert n == 1, pattern
    return new


@pytest.mark.parametrize(
    ("pattern", "repl", "key", "found"),
    [
        (r"^semi_axis_vertical = .*$", "", "chest.semi_axis_vertical", "missing"),
        (
            r"^semi_axis_lateral = .*$",
            'semi_axis_lateral = "wide"',
            "chest.semi_axis_lateral",
            "'wide'",
        ),
        (r"^depth = .*$", "depth = 0.40", "heart.depth", "0.4"),
        (r"^x = 0.05 .*$", "x = 0.30", "heart.x", "0.3"),
        (r"^clock = 10.5.*$", "clock = 12.0", "windows[1].clock", "12.0"),
        (r"^clock = 1.5 .*$", "clock = -1", "windows[0].clock", "-1"),
        (r'^id = "E3"$', 'id = "E7"', "windows[2].id", "'E7'"),
        (r"^x = 0.09 .*$", "x = 0.40", "windows[3].x", "0.4"),
        (r"^n_lateral = 6$", "n_lateral = 5", "evaluation_grid.n_lateral", "5 * 8"),
        (r"^name = \"average\"$", "name = 3", "name", "3"),
        (r"^top_z = .*$", "top_z = -0.10", "table.top_z", "-0.1"),
        (r"^\[heart\]$", "[hart]", "hart", "an unknown key"),
    ],
)
def test_malformed_file_raises_config_error_naming_file_and_key(
    tmp_path, pattern, repl, key, found
):
    """A malformed patient file raises ConfigError naming file, key, expected and found."""
    path = _write(tmp_path, _sub(_average_text(), pattern, repl))
    with pytest.raises(ConfigError) as info:
        load_patient(path)
    err = info.value
    assert err.path == str(path) and err.key == key
    assert str(path) in str(err) and f"'{key}'" in str(err)
    assert found in str(err.found) and err.expected


def test_unknown_patient_name_lists_valid_names():
    """An unknown short name raises ConfigError listing the bundled patients."""
    with pytest.raises(ConfigError, match="average"):
        load_patient("no_such_patient")


# ------------------------------------------------------------------------- outputs


def test_plot_writes_a_non_empty_png(patient, tmp_path):
    """plot_patient writes a PNG file (signature bytes, non-trivial size)."""
    out = plot_patient(patient, tmp_path / "patient.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_patient_table_lists_heart_windows_and_21_points(patient):
    """The table has a heart row, five window rows and 21 point rows with d and λ."""
    text = patient_table(patient)
    rows = [ln for ln in text.splitlines() if ln.startswith("| ")]
    names = [r.split("|")[1].strip() for r in rows]
    for n in ["H", "E1", "E5", "P1", "P16"]:
        assert n in names
    assert len(rows) == 2 + 1 + 5 + 21  # two header rows, heart, windows, points
    assert "| E5 | -0.0100 | -0.2200 |" in text and "| 1.500 |" in text


def test_window_dataclass_is_frozen(patient):
    """Window and Patient are immutable records; their arrays are read-only."""
    w = patient.windows[0]
    assert isinstance(w, Window)
    with pytest.raises(AttributeError):
        w.id = "E9"  # type: ignore[misc]
    with pytest.raises(ValueError):
        patient.p_points[0, 0] = 1.0
