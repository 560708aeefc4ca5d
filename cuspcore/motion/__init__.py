"""Assembly-mode changing motions around a cusp, certified (docs/design.md section 10).

In the slice rho1 = V of joint space, a small closed polygon around a certified cusp (rational
vertices in the (rho2, rho3) plane) starts inside the cusp region and crosses each branch of the
singular curve once.  Started on the right outer local mode, the pose followed along the loop
never meets a singularity and ends on the other outer mode: the robot changed its assembly mode
without crossing J = 0.

* ``pose``: the pose equations of one slice in floats and balls, the Krawczyk test of a piece;
* ``results``: pose boxes, modes, pieces, motions (data and views);
* ``path``: the assembly modes at one point (msolve) and ``follow_path``, the certified pieces;
* ``loops``: the loop around a cusp (floats) and ``motion``, the certified motion along it;
* ``modes``: ``mode_graph``, the modes at one point joined by certified motions.
"""
from .loops import loop_around, motion, real_mode_count
from .modes import ModeEdge, ModeGraph, base_point, mode_graph
from .path import assembly_modes, follow_path
from .results import Mode, Motion, Piece, PoseBox

__all__ = ["motion", "follow_path", "loop_around", "assembly_modes", "mode_graph", "base_point",
           "real_mode_count", "Motion", "Piece", "Mode", "PoseBox", "ModeGraph", "ModeEdge"]
