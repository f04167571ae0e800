"""Collision verification with FCL: every target configuration and every transition.

* :func:`verify_design` — check a design's target configurations and the transitions
  between them (joint paths and lifted probe paths) against the chest, the table and the
  robot itself; returns a :class:`CollisionReport`;
* :func:`build_robot_geometry`, :func:`build_scene`, :class:`CollisionChecker` — the
  pieces: link meshes on the DH frames, chest and table at p_s, clearance queries;
* :class:`CheckSettings` — every modelling and sampling choice, with its default.

``optdesign collide RESULTS_DIR`` runs it on the study's records
(:func:`optdesign.collision.results.verify_results`).
"""

from optdesign.collision.checks import CATEGORIES, CollisionChecker
from optdesign.collision.geometry import RobotGeometry, build_robot_geometry
from optdesign.collision.report import CollisionReport
from optdesign.collision.scene import Scene, build_scene
from optdesign.collision.settings import CheckSettings
from optdesign.collision.verify import verify_design

__all__ = [
    "CATEGORIES",
    "CheckSettings",
    "CollisionChecker",
    "CollisionReport",
    "RobotGeometry",
    "Scene",
    "build_robot_geometry",
    "build_scene",
    "verify_design",
]
