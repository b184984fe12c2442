"""Symmetric 3x3 covariances of a planar pose (x, y, theta), in plain floats.

A covariance is the tuple (xx, xy, xt, yy, yt, tt) of its upper triangle: the pose check
(`core.pose_check`) works on a few of them per fix, where numpy's call overhead would cost more
than the arithmetic. The inverse is taken by cofactors. Plain Python, no ROS.
"""
from __future__ import annotations

import math

__all__ = ['Cov', 'add', 'along_across', 'inverse', 'kalman_update', 'mahalanobis']

Cov = tuple[float, float, float, float, float, float]


def add(p: Cov, q: Cov) -> Cov:
    """P + Q: the covariance of the sum of two independent errors."""
    pxx, pxy, pxt, pyy, pyt, ptt = p
    qxx, qxy, qxt, qyy, qyt, qtt = q
    return pxx + qxx, pxy + qxy, pxt + qxt, pyy + qyy, pyt + qyt, ptt + qtt


def along_across(cov: Cov, heading: float) -> tuple[float, float]:
    """The position variances along and across a heading [rad] (the rotated xx and yy)."""
    xx, xy, _, yy, _, _ = cov
    c, s = math.cos(heading), math.sin(heading)
    return c * c * xx + 2 * c * s * xy + s * s * yy, s * s * xx - 2 * c * s * xy + c * c * yy


def inverse(s: Cov) -> Cov | None:
    """The inverse of a symmetric 3x3 matrix, by its cofactors; None if it is not positive."""
    xx, xy, xt, yy, yt, tt = s
    a, b, c = yy * tt - yt * yt, xt * yt - xy * tt, xy * yt - xt * yy
    det = xx * a + xy * b + xt * c
    if not det > 0.0:
        return None
    return (a / det, b / det, c / det, (xx * tt - xt * xt) / det, (xy * xt - xx * yt) / det,
            (xx * yy - xy * xy) / det)


def mahalanobis(v: tuple[float, float, float], cov: Cov) -> float:
    """v^T cov^-1 v (inf for a covariance that is not positive)."""
    inv = inverse(cov)
    if inv is None:
        return math.inf
    a, b, c, d, e, f = inv
    x, y, t = v
    return a * x * x + d * y * y + f * t * t + 2.0 * (b * x * y + c * x * t + e * y * t)


def kalman_update(p: Cov, s: Cov,
                  v: tuple[float, float, float]) -> tuple[tuple[float, float, float], Cov]:
    """The Kalman update of prediction covariance P by innovation v of covariance S.

    K v and (I - K) P, with K = P S^-1; S must be positive (it is P plus a fix's noise).
    """
    inv = inverse(s)
    assert inv is not None, s
    ia, ib, ic, id_, ie, if_ = inv
    pxx, pxy, pxt, pyy, pyt, ptt = p
    # K = P S^-1, row by row.
    k11, k12, k13 = pxx * ia + pxy * ib + pxt * ic, pxx * ib + pxy * id_ + pxt * ie, (
        pxx * ic + pxy * ie + pxt * if_)
    k21, k22, k23 = pxy * ia + pyy * ib + pyt * ic, pxy * ib + pyy * id_ + pyt * ie, (
        pxy * ic + pyy * ie + pyt * if_)
    k31, k32, k33 = pxt * ia + pyt * ib + ptt * ic, pxt * ib + pyt * id_ + ptt * ie, (
        pxt * ic + pyt * ie + ptt * if_)
    x, y, t = v
    correction = (k11 * x + k12 * y + k13 * t, k21 * x + k22 * y + k23 * t,
                  k31 * x + k32 * y + k33 * t)
    # (I - K) P = P - K P; K P is symmetric (P S^-1 P), its upper triangle is taken.
    return correction, (pxx - (k11 * pxx + k12 * pxy + k13 * pxt),
                        pxy - (k11 * pxy + k12 * pyy + k13 * pyt),
                        pxt - (k11 * pxt + k12 * pyt + k13 * ptt),
                        pyy - (k21 * pxy + k22 * pyy + k23 * pyt),
                        pyt - (k21 * pxt + k22 * pyt + k23 * ptt),
                        ptt - (k31 * pxt + k32 * pyt + k33 * ptt))
