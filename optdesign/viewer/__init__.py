"""A 3D viewer of a stored optimum in the browser (viser): :class:`DesignViewer`."""

from optdesign.viewer.app import DesignViewer

__all__ = ["DesignViewer"]
