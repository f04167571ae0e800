"""Patient model of paper 001 §3.1: elliptic-cylinder chest, heart, windows and grids.

All coordinates are in the patient frame Σ_S (origin S at the base of the throat, ``y_S``
to the head, ``z_S`` up, ``x_S`` to the patient's left), in metres. The data come from a
TOML file under ``patient/`` (see ``patient/average.toml``); :func:`load_patient` validates
every key and raises :class:`~optdesign.errors.ConfigError` naming file, key, expected and
found value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optdesign.config import Table, check_limits, load_toml, resolve_data_file
from optdesign.errors import InputError
from optdesign.patient import keys as declared

WINDOW_IDS = ("E1", "E2", "E3", "E4", "E5")
SUBCOSTAL_ID = "E5"
N_SAMPLE_POINTS = 16
N_GRID_POINTS = 48



def _frozen(a: np.ndarray) -> np.ndarray:
    """Return a read-only float copy of ``a``."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def clock_direction(clock: float) -> np.ndarray:
    """Return the unit vector of a "clock" direction on the chest, in Σ_S.

    Args:
        clock: Hour in [0, 12); 12 (= 0) is the head (+y_S), 3 the patient's left (+x_S).

    Returns:
        ``(sin(30°·h), cos(30°·h), 0)``, shape (3,).
    """
    h = math.radians(30.0 * clock)
    return np.array([math.sin(h), math.cos(h), 0.0])


@dataclass(frozen=True, eq=False)
class Window:
    """An acoustic window E_j (paper 001 §2.1, §3.6).

    Attributes:
        id: ``"E1"`` … ``"E5"``.
        name: Anatomical name (``suprasternal``, ``left_parasternal``, ...).
        position: Point on the chest surface in Σ_S [m], shape (3,).
        x_tilde: Unit direction x̃ of the probe lateral axis in Σ_S, in the coronal plane,
            shape (3,); it is projected onto the plane normal to z_p when a pose is built.
        clock: The same direction as a clock hour in [0, 12) (12 = head, 3 = left).
    """

    id: str
    name: str
    position: np.ndarray
    x_tilde: np.ndarray
    clock: float


@dataclass(frozen=True, eq=False)
class ExamTable:
    """Examination table under the patient, an axis-aligned box in Σ_S.

    Attributes:
        top_z: Height of the table top [m].
        thickness: Thickness of the modelled table-top slab [m].
        width: Lateral size, centred on x = 0 [m].
        y_head_end: Longitudinal coordinate of the head end [m].
        length: Longitudinal size, from the head end towards the feet [m].
    """

    top_z: float
    thickness: float
    width: float
    y_head_end: float
    length: float

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre and half-extents of the table box in Σ_S.

        Returns:
            ``(centre, half_extents)``, each shape (3,) [m].
        """
        centre = np.array(
            [0.0, self.y_head_end - self.length / 2.0, self.top_z - self.thickness / 2.0]
        )
        half = np.array([self.width / 2.0, self.length / 2.0, self.thickness / 2.0])
        return centre, half


@dataclass(frozen=True, eq=False)
class Patient:
    """Patient model (paper 001 §3.1), all in Σ_S and SI units.

    Attributes:
        path: File the model was read from.
        name: Short name of the model.
        description: Free text.
        semi_axis_lateral: Semi-axis a of the chest ellipse along x_S [m].
        semi_axis_vertical: Semi-axis b along z_S [m]; the axis is at z = -b.
        torso_y_range: ``(y_min, y_max)`` of the modelled torso [m].
        table: The examination table.
        heart: Heart point H, shape (3,) [m].
        heart_depth: Depth of H below the surface, along -z_S [m].
        windows: The five windows E1 … E5, in that order.
        p_points: Sample points P1 … P16 on the surface, shape (16, 3) [m].
        grid48: Evaluation grid G1 … G48 on the surface, shape (48, 3) [m].
        sample_grid_shape: ``(n_longitudinal, n_lateral)`` of the P grid.
        grid48_shape: ``(n_longitudinal, n_lateral)`` of the 48-point grid.
    """

    path: Path
    name: str
    description: str
    semi_axis_lateral: float
    semi_axis_vertical: float
    torso_y_range: tuple[float, float]
    table: ExamTable
    heart: np.ndarray
    heart_depth: float
    windows: tuple[Window, ...]
    p_points: np.ndarray
    grid48: np.ndarray
    sample_grid_shape: tuple[int, int]
    grid48_shape: tuple[int, int]

    @property
    def torso_length(self) -> float:
        """Longitudinal length of the modelled torso [m]."""
        return self.torso_y_range[1] - self.torso_y_range[0]

    @property
    def window_positions(self) -> np.ndarray:
        """Positions of E1 … E5 in Σ_S, shape (5, 3) [m]."""
        return np.array([w.position for w in self.windows])

    def window(self, window_id: str) -> Window:
        """Return the window with the given id (``"E1"`` … ``"E5"``)."""
        for w in self.windows:
            if w.id == window_id:
                return w
        raise InputError(f"no window {window_id!r}; valid ids are {list(WINDOW_IDS)}")

    def surface_z(self, x: float | np.ndarray) -> float | np.ndarray:
        """Height of the upper chest surface above lateral coordinate x (§3.1).

        ``z(x) = -b + b·sqrt(1 - (x/a)²)``: the top line passes through S.

        Args:
            x: Lateral coordinate(s) in Σ_S [m], with |x| ≤ a.

        Returns:
            z in Σ_S [m], same shape as ``x``.

        Raises:
            InputError: If some |x| exceeds the lateral semi-axis.
        """
        a, b = self.semi_axis_lateral, self.semi_axis_vertical
        xa = np.asarray(x, dtype=float)
        if np.any(np.abs(xa) > a):
            raise InputError(f"lateral coordinate outside the chest ellipse |x| <= {a}: {x}")
        z = -b + b * np.sqrt(1.0 - (xa / a) ** 2)
        return float(z) if z.ndim == 0 else z

    def surface_normal(self, x: float | np.ndarray) -> np.ndarray:
        """Outward unit normal of the chest surface above lateral coordinate x.

        Args:
            x: Lateral coordinate(s) in Σ_S [m], with |x| ≤ a.

        Returns:
            Normal(s) in Σ_S, shape (3,) for scalar ``x`` or (..., 3).
        """
        a, b = self.semi_axis_lateral, self.semi_axis_vertical
        xa = np.asarray(x, dtype=float)
        z = np.asarray(self.surface_z(xa))
        # Gradient of x²/a² + (z + b)²/b² - 1.
        n = np.stack([xa / a**2, np.zeros_like(xa), (z + b) / b**2], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def project(self, x: float | np.ndarray, y: float | np.ndarray) -> np.ndarray:
        """Project coronal-plane points (x, y) along z_S onto the chest surface.

        Args:
            x: Lateral coordinate(s) [m].
            y: Longitudinal coordinate(s) [m], broadcastable with ``x``.

        Returns:
            Points in Σ_S, shape (..., 3) [m].
        """
        xa, ya = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return np.stack([xa, ya, np.asarray(self.surface_z(xa))], axis=-1)

    def contains(self, point: np.ndarray) -> bool:
        """Whether a point lies strictly inside the chest (ellipse and torso length)."""
        x, y, z = np.asarray(point, dtype=float)
        a, b = self.semi_axis_lateral, self.semi_axis_vertical
        inside = (x / a) ** 2 + ((z + b) / b) ** 2 < 1.0
        return bool(inside and self.torso_y_range[0] < y < self.torso_y_range[1])


# --------------------------------------------------------------------------- loading
#: The range of every number of a patient file: the grids' counts, the windows' clock
#: positions [h], and every length [m] within 5 m of S (a chest, a table, a heart beyond
#: that is not a patient's).
LIMITS = {"*.n_lateral": (2, 100), "*.n_longitudinal": (2, 100), "windows.clock": (0.0, 12.0),
          "*.*": (-5.0, 5.0)}



def _range(t: Table, key: str) -> tuple[float, float]:
    """Read a two-number range with distinct ends."""
    lo, hi = t.vector(key, 2)
    if lo == hi:
        raise t.error(key, "two distinct numbers [start, end]", repr([lo, hi]))
    return lo, hi


def _check_lateral(t: Table, key: str, x: float, a: float) -> None:
    """Reject a lateral coordinate outside the chest ellipse."""
    if abs(x) >= a:
        raise t.error(key, f"a lateral coordinate inside the chest ellipse |x| < {a}", repr(x))


def _check_longitudinal(t: Table, key: str, y: float, y_range: tuple[float, float]) -> None:
    """Reject a longitudinal coordinate outside the modelled torso."""
    if not y_range[0] <= y <= y_range[1]:
        raise t.error(key, f"a longitudinal coordinate within the torso {list(y_range)}", repr(y))


def _grid(
    t: Table, count: int, a: float, y_range: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """Coronal-plane grid (x, y), row-major from head to feet, right to left."""
    t.unknown_keys(declared.GRID_NAMES)
    x0, x1 = _range(t, "x_range")
    y0, y1 = _range(t, "y_range")
    for key, x in (("x_range", x0), ("x_range", x1)):
        _check_lateral(t, key, x, a)
    for key, y in (("y_range", y0), ("y_range", y1)):
        _check_longitudinal(t, key, y, y_range)
    n_lat = t.integer("n_lateral", minimum=2)
    n_long = t.integer("n_longitudinal", minimum=2)
    if n_lat * n_long != count:
        raise t.error("n_lateral", f"n_lateral * n_longitudinal == {count}", f"{n_lat} * {n_long}")
    xs = np.linspace(min(x0, x1), max(x0, x1), n_lat)  # patient's right → left
    ys = np.linspace(max(y0, y1), min(y0, y1), n_long)  # head → feet
    Y, X = np.meshgrid(ys, xs, indexing="ij")
    return X.ravel(), Y.ravel(), (n_long, n_lat)


def load_patient(name_or_path: str | Path = "average") -> Patient:
    """Load and validate a patient file (paper 001 §3.1).

    Args:
        name_or_path: A name under ``patient/`` (``"average"``) or a path to a TOML file.

    Returns:
        The validated :class:`Patient`, in Σ_S and SI units.

    Raises:
        ConfigError: If the file is missing or malformed (missing key, wrong type, a point
            outside the chest ellipse or torso, heart not inside the chest, wrong grid
            counts, window ids not E1 … E5, clock outside [0, 12)); the message names the
            file, the key, what was expected and what was found.
    """
    path = resolve_data_file(name_or_path, "patient")
    root = Table(load_toml(path), path)
    check_limits(path, root.data, LIMITS)
    root.unknown_keys(declared.TOP.names)
    name = root.string("name")
    description = root.string("description", "")

    # Chest: elliptic cylinder along y_S with its top line through S.
    chest = root.table("chest")
    chest.unknown_keys(declared.CHEST.names)
    a = chest.number("semi_axis_lateral", positive=True)
    b = chest.number("semi_axis_vertical", positive=True)
    y_top = chest.number("y_top")
    length = chest.number("length", positive=True)
    y_range = (y_top - length, y_top)

    def surface_z(x: float) -> float:
        return -b + b * math.sqrt(1.0 - (x / a) ** 2)

    # Examination table below the patient.
    tt = root.table("table")
    tt.unknown_keys(declared.TABLE.names)
    table = ExamTable(
        top_z=tt.number("top_z"),
        thickness=tt.number("thickness", positive=True),
        width=tt.number("width", positive=True),
        y_head_end=tt.number("y_head_end"),
        length=tt.number("length", positive=True),
    )
    if table.top_z > -2.0 * b + 1e-9:
        raise tt.error(
            "top_z", f"a height at or below the chest's lowest line {-2 * b}", repr(table.top_z)
        )
    if table.y_head_end < y_range[1] or table.y_head_end - table.length > y_range[0]:
        raise tt.error(
            "length",
            f"a table spanning the torso {list(y_range)}",
            repr([table.y_head_end - table.length, table.y_head_end]),
        )

    # Heart: a point inside the chest, given by (x, y) and its depth below the skin.
    ht = root.table("heart")
    ht.unknown_keys(declared.HEART.names)
    hx, hy, depth = ht.number("x"), ht.number("y"), ht.number("depth", positive=True)
    _check_lateral(ht, "x", hx, a)
    heart = np.array([hx, hy, surface_z(hx) - depth])
    if not (hx / a) ** 2 + ((heart[2] + b) / b) ** 2 < 1.0:
        raise ht.error("depth", "a depth that keeps the heart inside the chest", repr(depth))
    if not y_range[0] < hy < y_range[1]:
        raise ht.error("y", f"a point inside the torso {list(y_range)}", repr(hy))

    # Windows E1..E5.
    wts = root.tables("windows")
    if len(wts) != len(WINDOW_IDS):
        raise root.error(
            "windows", f"{len(WINDOW_IDS)} windows {list(WINDOW_IDS)}", f"{len(wts)} windows"
        )
    windows = []
    for want, wt in zip(WINDOW_IDS, wts, strict=True):
        wt.unknown_keys(declared.WINDOW.names)
        wid = wt.string("id")
        if wid != want:
            raise wt.error("id", f"{want!r} (windows in the order {list(WINDOW_IDS)})", repr(wid))
        wname = wt.string("name")
        if wid == SUBCOSTAL_ID and wname != "subcostal":
            raise wt.error("name", "'subcostal' (E5 carries ν = 1.5 in eq. 11)", repr(wname))
        x, y = wt.number("x"), wt.number("y")
        _check_lateral(wt, "x", x, a)
        _check_longitudinal(wt, "y", y, y_range)
        clock = wt.number("clock")
        if not 0.0 <= clock < 12.0:
            raise wt.error("clock", "an hour in [0, 12) (12 o'clock is written 0)", repr(clock))
        windows.append(
            Window(
                wid, wname, _frozen([x, y, surface_z(x)]), _frozen(clock_direction(clock)), clock
            )
        )
    names = [w.name for w in windows]
    if len(set(names)) != len(names):
        raise root.error("windows", "distinct window names", repr(names))

    # Grids: 16 sample points and the 48-point evaluation grid, projected on the surface.
    grids = []
    for key, count in (("sample_grid", N_SAMPLE_POINTS), ("evaluation_grid", N_GRID_POINTS)):
        X, Y, shape = _grid(root.table(key), count, a, y_range)
        Z = -b + b * np.sqrt(1.0 - (X / a) ** 2)
        grids.append((_frozen(np.stack([X, Y, Z], axis=1)), shape))

    return Patient(
        path=path,
        name=name,
        description=description,
        semi_axis_lateral=a,
        semi_axis_vertical=b,
        torso_y_range=y_range,
        table=table,
        heart=_frozen(heart),
        heart_depth=depth,
        windows=tuple(windows),
        p_points=grids[0][0],
        grid48=grids[1][0],
        sample_grid_shape=grids[0][1],
        grid48_shape=grids[1][1],
    )


def bundle_patient(path: str | Path, dest: Path) -> dict:
    """Copy a patient file into ``dest`` (a results folder's ``patient/``) under its own name.

    A patient file names no other file, so the copy, byte for byte the original, reads the
    same patient wherever the folder goes.

    Returns:
        The record of the copy: ``file`` (its name in ``dest``), ``source`` (the original,
        absolute) and ``sha256`` (of its bytes).
    """
    import hashlib
    import shutil

    path = Path(path)
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(path, dest / path.name)
    return {"file": path.name, "source": str(path.resolve()),
            "sha256": hashlib.sha256((dest / path.name).read_bytes()).hexdigest()}
