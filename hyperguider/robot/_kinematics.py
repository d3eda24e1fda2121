"""Numba kernels for one leg: a serial chain of three revolute joints hanging off the trunk.

Pinocchio is the reference (the tests compare against its FK), but a Python-level Newton loop
over pinocchio calls costs tens of microseconds per iteration. The leg is tiny, so its forward
kinematics, Jacobian and damped-least-squares IK are written out here once, for any joint axes
and offsets read from the model (no closed form per robot family), in scalar code without BLAS
calls or allocations in the loop.

A chain is packed into one float array (`pack_chain`) so a call type-checks few arguments:
joint k's placement in its parent joint frame (rotation, translation; k = 0: in the trunk),
the joint axes in their own frames, the foot point in the last joint frame, the joint limits
and the reach (an upper bound on the hip-to-foot distance).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_ROT = 0  # 3 x 9: placement rotations (row-major)
_TR = 27  # 3 x 3: placement translations
_AX = 36  # 3 x 3: axes
_FOOT = 45
_LO = 48
_HI = 51
_REACH = 54
CHAIN_SIZE = 55
IK_TOL = 1e-6
"""Largest foot-position error (m) of a solved leg."""


def pack_chain(
    placements: np.ndarray,
    axes: np.ndarray,
    foot: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    reach: float,
) -> np.ndarray:
    """One (55,) float array describing a leg for the kernels below."""
    c = np.empty(CHAIN_SIZE)
    c[_ROT:_TR] = np.asarray(placements)[:, :3, :3].reshape(-1)
    c[_TR:_AX] = np.asarray(placements)[:, :3, 3].reshape(-1)
    c[_AX:_FOOT] = np.asarray(axes).reshape(-1)
    c[_FOOT:_LO] = foot
    c[_LO:_HI] = lower
    c[_HI:_REACH] = upper
    c[_REACH] = reach
    return c


@njit(cache=True)
def _chain_fk(c, q, origins, axes_out):  # pragma: no cover - numba
    """Foot position (returned as a 3-tuple); fills joint origins and world axes (3, 3)."""
    # Running frame R (3x3 as scalars in an array), p.
    R = np.eye(3)
    p0 = 0.0
    p1 = 0.0
    p2 = 0.0
    M = np.empty((3, 3))
    for k in range(3):
        b = _ROT + 9 * k
        t = _TR + 3 * k
        # p += R @ t_k
        tx, ty, tz = c[t], c[t + 1], c[t + 2]
        p0, p1, p2 = (
            p0 + R[0, 0] * tx + R[0, 1] * ty + R[0, 2] * tz,
            p1 + R[1, 0] * tx + R[1, 1] * ty + R[1, 2] * tz,
            p2 + R[2, 0] * tx + R[2, 1] * ty + R[2, 2] * tz,
        )
        # Joint rotation about its axis (Rodrigues), composed with the placement rotation.
        a = _AX + 3 * k
        x, y, z = c[a], c[a + 1], c[a + 2]
        cs = np.cos(q[k])
        sn = np.sin(q[k])
        v = 1.0 - cs
        J00 = v * x * x + cs
        J01 = v * x * y - sn * z
        J02 = v * x * z + sn * y
        J10 = v * x * y + sn * z
        J11 = v * y * y + cs
        J12 = v * y * z - sn * x
        J20 = v * x * z - sn * y
        J21 = v * y * z + sn * x
        J22 = v * z * z + cs
        for i in range(3):
            r0 = R[i, 0] * c[b] + R[i, 1] * c[b + 3] + R[i, 2] * c[b + 6]
            r1 = R[i, 0] * c[b + 1] + R[i, 1] * c[b + 4] + R[i, 2] * c[b + 7]
            r2 = R[i, 0] * c[b + 2] + R[i, 1] * c[b + 5] + R[i, 2] * c[b + 8]
            M[i, 0] = r0 * J00 + r1 * J10 + r2 * J20
            M[i, 1] = r0 * J01 + r1 * J11 + r2 * J21
            M[i, 2] = r0 * J02 + r1 * J12 + r2 * J22
        for i in range(3):
            for j in range(3):
                R[i, j] = M[i, j]
        origins[k, 0] = p0
        origins[k, 1] = p1
        origins[k, 2] = p2
        for i in range(3):
            axes_out[k, i] = R[i, 0] * x + R[i, 1] * y + R[i, 2] * z
    fx, fy, fz = c[_FOOT], c[_FOOT + 1], c[_FOOT + 2]
    return (
        p0 + R[0, 0] * fx + R[0, 1] * fy + R[0, 2] * fz,
        p1 + R[1, 0] * fx + R[1, 1] * fy + R[1, 2] * fz,
        p2 + R[2, 0] * fx + R[2, 1] * fy + R[2, 2] * fz,
    )


@njit(cache=True)
def leg_fk(c: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Foot position (3,) in the trunk frame for the leg's three joint angles."""
    origins = np.empty((3, 3))
    axes = np.empty((3, 3))
    f = _chain_fk(c, q, origins, axes)
    out = np.empty(3)
    out[0], out[1], out[2] = f
    return out


@njit(cache=True)
def _newton(c, target, q, tol, max_iter):  # pragma: no cover - numba
    """Projected damped-least-squares Newton, in place on q. Returns the residual norm."""
    origins = np.empty((3, 3))
    axes = np.empty((3, 3))
    jac = np.empty((3, 3))
    dq = np.empty(3)
    err = 1e18
    for it in range(max_iter + 1):
        f0, f1, f2 = _chain_fk(c, q, origins, axes)
        e0, e1, e2 = target[0] - f0, target[1] - f1, target[2] - f2
        err = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if err < tol or it == max_iter:
            break
        for k in range(3):  # column k: axis_k x (foot - origin_k)
            r0, r1, r2 = f0 - origins[k, 0], f1 - origins[k, 1], f2 - origins[k, 2]
            a0, a1, a2 = axes[k, 0], axes[k, 1], axes[k, 2]
            jac[0, k] = a1 * r2 - a2 * r1
            jac[1, k] = a2 * r0 - a0 * r2
            jac[2, k] = a0 * r1 - a1 * r0
        # Damping grows with the error so far-off or singular targets take bounded steps.
        lam2 = 1e-8 + 0.05 * err * err
        # A = J J^T + lam2 I (symmetric), solve A y = e by its adjugate, dq = J^T y.
        a00 = jac[0, 0] ** 2 + jac[0, 1] ** 2 + jac[0, 2] ** 2 + lam2
        a11 = jac[1, 0] ** 2 + jac[1, 1] ** 2 + jac[1, 2] ** 2 + lam2
        a22 = jac[2, 0] ** 2 + jac[2, 1] ** 2 + jac[2, 2] ** 2 + lam2
        a01 = jac[0, 0] * jac[1, 0] + jac[0, 1] * jac[1, 1] + jac[0, 2] * jac[1, 2]
        a02 = jac[0, 0] * jac[2, 0] + jac[0, 1] * jac[2, 1] + jac[0, 2] * jac[2, 2]
        a12 = jac[1, 0] * jac[2, 0] + jac[1, 1] * jac[2, 1] + jac[1, 2] * jac[2, 2]
        c00 = a11 * a22 - a12 * a12
        c01 = a02 * a12 - a01 * a22
        c02 = a01 * a12 - a02 * a11
        c11 = a00 * a22 - a02 * a02
        c12 = a01 * a02 - a00 * a12
        c22 = a00 * a11 - a01 * a01
        det = a00 * c00 + a01 * c01 + a02 * c02
        y0 = (c00 * e0 + c01 * e1 + c02 * e2) / det
        y1 = (c01 * e0 + c11 * e1 + c12 * e2) / det
        y2 = (c02 * e0 + c12 * e1 + c22 * e2) / det
        step = 0.0
        for k in range(3):
            dq[k] = jac[0, k] * y0 + jac[1, k] * y1 + jac[2, k] * y2
            step = max(step, abs(dq[k]))
        scale = 0.5 / step if step > 0.5 else 1.0
        for k in range(3):
            v = q[k] + scale * dq[k]
            lo, hi = c[_LO + k], c[_HI + k]
            q[k] = lo if v < lo else (hi if v > hi else v)
    return err


@njit(cache=True)
def _solve_rows(c, target, seeds, first, tol, out):  # pragma: no cover - numba
    """`leg_ik` from seed rows `first`.. of `seeds`, the answer written to `out` (3,)."""
    d0 = target[0] - c[_TR]
    d1 = target[1] - c[_TR + 1]
    d2 = target[2] - c[_TR + 2]
    for k in range(3):
        out[k] = seeds[first, k]
    if np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) > c[_REACH]:
        return False
    best_err = 1e18
    q = np.empty(3)
    for s in range(first, seeds.shape[0]):
        for k in range(3):
            q[k] = min(max(seeds[s, k], c[_LO + k]), c[_HI + k])
        err = _newton(c, target, q, tol, 30)
        if err < best_err:
            best_err = err
            for k in range(3):  # not out[:] = q: its shape check costs ~5 s to compile
                out[k] = q[k]
        if err < tol:
            return True
    return False


@njit(cache=True)
def leg_ik(c: np.ndarray, target: np.ndarray, seeds: np.ndarray, tol: float):
    """Joint angles putting the foot on target (trunk frame), tried from each seed row in turn.

    Returns (q (3,), ok). ok is False when the target is beyond the leg's reach or no seed
    converges within the limits; q is then the closest configuration found."""
    best = np.empty(3)
    ok = _solve_rows(c, target, seeds, np.int64(0), tol, best)  # int64: legs_ik's build
    return best, ok


@njit(cache=True)
def legs_ik(chains, targets, seeds, first, tol, joints, ok):  # pragma: no cover - numba
    """Every leg's `leg_ik` in one call (Python's per-call cost is most of one leg's solve):
    leg i from its seed rows `first`.. of `seeds[i]`, into `joints` (12,) and `ok` (4,)."""
    q = np.empty(3)
    for i in range(chains.shape[0]):
        ok[i] = _solve_rows(chains[i], targets[i], seeds[i], first, tol, q)
        for k in range(3):
            joints[3 * i + k] = q[k]


@njit(cache=True)
def stance_ik(chains, targets, seeds, legs, step, tol, joints):  # pragma: no cover - numba
    """`legs` (4,) bool re-solved for their `targets` seeded with their values in `joints`
    (12,), in place, each checked to move no joint more than `step`; stops at the first leg
    that fails. Returns (that leg or -1, whether it failed the IK (else the step))."""
    q = np.empty(3)
    for i in range(chains.shape[0]):
        if not legs[i]:
            continue
        for k in range(3):
            seeds[i, 0, k] = joints[3 * i + k]
        if not _solve_rows(chains[i], targets[i], seeds[i], np.int64(0), tol, q):
            return i, True
        jump = 0.0
        for k in range(3):
            jump = max(jump, abs(q[k] - joints[3 * i + k]))
        if jump > step:
            return i, False
        for k in range(3):
            joints[3 * i + k] = q[k]
    return -1, False


@njit(cache=True)
def chain_ik(c, targets, seeds, q3, step, tol, out):  # pragma: no cover - numba
    """One leg by continuation along `targets` (m, 3): each point's IK seeded with the one
    before's (from `q3`, in place), checked to move no joint more than `step`; the answers
    in `out` (m, 3). Returns (the first point that failed or -1, whether it failed the IK
    (else the step))."""
    q = np.empty(3)
    for j in range(targets.shape[0]):
        for k in range(3):
            seeds[0, k] = q3[k]
        if not _solve_rows(c, targets[j], seeds, np.int64(0), tol, q):
            return j, True
        jump = 0.0
        for k in range(3):
            jump = max(jump, abs(q[k] - q3[k]))
        if jump > step:
            return j, False
        for k in range(3):
            q3[k] = q[k]
            out[j, k] = q[k]
    return -1, False


@njit(cache=True)
def configuration(T, joints, index, q):  # pragma: no cover - numba
    """Pinocchio q from a 4x4 trunk pose and 12 joints, into `q` (zeroed here): position,
    unit quaternion (x, y, z, w) of the rotation (Eigen's method, as pinocchio's
    SE3ToXYZQUAT), the joints at `index`. One call: building it with pinocchio's SE3 and
    numpy cost ~10 us, and the crawl builds ~11 a state."""
    for k in range(q.shape[0]):
        q[k] = 0.0
    for k in range(3):
        q[k] = T[k, 3]
    tr = T[0, 0] + T[1, 1] + T[2, 2]
    if tr > 0.0:
        t = np.sqrt(tr + 1.0)
        q[6] = 0.5 * t
        t = 0.5 / t
        q[3] = (T[2, 1] - T[1, 2]) * t
        q[4] = (T[0, 2] - T[2, 0]) * t
        q[5] = (T[1, 0] - T[0, 1]) * t
    else:
        i = 0
        if T[1, 1] > T[0, 0]:
            i = 1
        if T[2, 2] > T[i, i]:
            i = 2
        j = (i + 1) % 3
        k = (j + 1) % 3
        t = np.sqrt(T[i, i] - T[j, j] - T[k, k] + 1.0)
        q[3 + i] = 0.5 * t
        t = 0.5 / t
        q[6] = (T[k, j] - T[j, k]) * t
        q[3 + j] = (T[j, i] + T[i, j]) * t
        q[3 + k] = (T[k, i] + T[i, k]) * t
    for k in range(index.shape[0]):
        q[index[k]] = joints[k]


@njit(cache=True)
def legs_ik_world(chains, T, feet, seeds, first, tol, joints, ok):  # pragma: no cover - numba
    """`legs_ik` for world foot points `feet` (4, 3) and a 4x4 world trunk pose `T`: the
    points taken into the trunk frame here, in the same call. Returns whether all solved."""
    local = np.empty((4, 3))
    for i in range(4):
        d0 = feet[i, 0] - T[0, 3]
        d1 = feet[i, 1] - T[1, 3]
        d2 = feet[i, 2] - T[2, 3]
        for k in range(3):
            local[i, k] = d0 * T[0, k] + d1 * T[1, k] + d2 * T[2, k]
    legs_ik(chains, local, seeds, first, tol, joints, ok)
    for i in range(4):
        if not ok[i]:
            return False
    return True


@njit(cache=True)
def pose_on_line(p0, p1, R0, w, u, T):  # pragma: no cover - numba
    """The 4x4 trunk pose `T` a fraction `u` of the way from (p0, R0) to (p1, R0 exp(w)):
    R0 exp3(u w) (Rodrigues) and the straight line between the positions."""
    x, y, z = u * w[0], u * w[1], u * w[2]
    th2 = x * x + y * y + z * z
    th = np.sqrt(th2)
    if th < 1e-6:  # the series, as pinocchio's exp3 near zero
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        a = np.sin(th) / th
        b = (1.0 - np.cos(th)) / th2
    E = np.empty((3, 3))
    E[0, 0] = 1.0 - b * (y * y + z * z)
    E[0, 1] = -a * z + b * x * y
    E[0, 2] = a * y + b * x * z
    E[1, 0] = a * z + b * x * y
    E[1, 1] = 1.0 - b * (x * x + z * z)
    E[1, 2] = -a * x + b * y * z
    E[2, 0] = -a * y + b * x * z
    E[2, 1] = a * x + b * y * z
    E[2, 2] = 1.0 - b * (x * x + y * y)
    for i in range(3):
        for j in range(3):
            T[i, j] = R0[i, 0] * E[0, j] + R0[i, 1] * E[1, j] + R0[i, 2] * E[2, j]
        T[i, 3] = (1.0 - u) * p0[i] + u * p1[i]
        T[3, i] = 0.0
    T[3, 3] = 1.0
