"""The chosen design as an artefact: URDF of a stored optimum and its configurations.

:func:`export_record` writes, for one ``<robot>.json`` of a results folder, the robot's URDF
with the design's end-effector (:mod:`.urdf`), its meshes, and ``configurations.json``
(the target configurations in the URDF's joints).
"""

from optdesign.export.record import export_record
from optdesign.export.urdf import robot_urdf

__all__ = ["export_record", "robot_urdf"]
