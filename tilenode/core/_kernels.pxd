"""C declarations of tilenode/core/_kernels.pyx shared with the node's kernels
(``cimport``): plate corners and α on C arrays. Lengths in mm, angles in rad."""


cdef struct Plan:
    bint facing  # False: no facing plan (the link is not along a grid axis)
    int axis, a0, a1, an0, an1
    double sign
    bint straight_first


# a kinematics.FacingPlan (or None) as a Plan
cdef int _plan(object plan, Plan* out) except -1
# kinematics.corners of the pose (delta, phi, r) moved by (ox, oy), into out[12]
cdef int _corners(double delta, double phi, double r, double edge, double height,
                  double ox, double oy, double* out) except -1
# kinematics.alpha_facing of corners a[12] against b[12]
cdef double _facing(double* a, double* b, Plan* p) noexcept
# kinematics.alpha_corners of corners a[12] against b[12]
cdef double _alpha_corners(double* a, double* b) noexcept
