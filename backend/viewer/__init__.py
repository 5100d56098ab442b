"""The 3D view of the GEISS gantry (viser): scene geometry, motion, live server, recordings."""

from backend.viewer.animation import AEHit, Animation, from_columns, from_trace
from backend.viewer.server import Viewer, port_is_free

__all__ = ["AEHit", "Animation", "Viewer", "from_columns", "from_trace", "port_is_free"]
