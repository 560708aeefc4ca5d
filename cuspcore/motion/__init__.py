"""Assembly-mode changing motions around a cusp, certified (docs/design.md section 10).

In the slice rho1 = V of joint space, a small closed polygon around a certified cusp (rational
vertices in the (rho2, rho3) plane) starts inside the cusp region and crosses each branch of the
singular curve once.  Started on the right outer local mode, the pose followed along the loop
never meets a singularity and ends on the other outer mode: the robot changed its assembly mode
without crossing J = 0.

* ``pose``: the pose equations of one slice in floats and balls, the Krawczyk test of a box of
  poses that follows the pose (a parallelepiped in the Jacobian's singular frame);
* ``results``: pose boxes, modes, pieces, motions (data and views);
* ``path``: the assembly modes at one point (msolve) and ``follow_path``, the certified pieces;
* ``torus``, ``branches``: the slice's torus of poses and the two branches of the singular
  curve at a cusp (floats, steering);
* ``loops``: the loop aimed at a cusp (floats) and ``motion``, the certified motion along it;
  ``motions`` for every cusp of a slice;
* ``approach``: paths from a point of the slice to a loop, planned around the singular curve;
* ``modes``: ``mode_graph``, the modes at one point joined by certified motions.
"""
from .loops import Loop, loop_around, motion, motions, real_mode_count
from .modes import ModeEdge, ModeGraph, ModePair, base_point, mode_graph
from .path import assembly_modes, follow_path
from .results import Frame, Mode, Motion, Piece, PoseBox, Refusal, motions_table

__all__ = ["motion", "motions", "motions_table", "follow_path", "loop_around", "assembly_modes",
           "mode_graph", "base_point", "real_mode_count", "Loop", "Motion", "Refusal", "Piece",
           "Frame", "Mode", "PoseBox", "ModeGraph", "ModeEdge", "ModePair"]
