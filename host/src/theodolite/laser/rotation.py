"""Rotations of the receiver: z-y-x Euler angles (yaw, pitch, roll, as the setup file and the
scene spell them), and the rotation vector (axis times angle) the pose solver perturbs."""

from __future__ import annotations

import numpy as np


def from_euler_deg(deg) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll), angles in degrees."""
    a, b, c = np.deg2rad(np.asarray(deg, float))
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rx = np.array([[1, 0, 0], [0, np.cos(c), -np.sin(c)], [0, np.sin(c), np.cos(c)]])
    return rz @ ry @ rx


def to_euler_deg(rot: np.ndarray) -> np.ndarray:
    """(yaw, pitch, roll) in degrees of a rotation matrix; the inverse of from_euler_deg."""
    pitch = np.arcsin(np.clip(-rot[2, 0], -1.0, 1.0))
    yaw = np.arctan2(rot[1, 0], rot[0, 0])
    roll = np.arctan2(rot[2, 1], rot[2, 2])
    return np.rad2deg([yaw, pitch, roll])


def skew(v) -> np.ndarray:
    """[v]x: skew(v) @ u == cross(v, u)."""
    x, y, z = np.asarray(v, float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def exp_map(w) -> np.ndarray:
    """Rotation by the rotation vector w (radians; Rodrigues' formula)."""
    w = np.asarray(w, float)
    angle = float(np.linalg.norm(w))
    k = skew(w)
    if angle < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + np.sin(angle) / angle * k + (1 - np.cos(angle)) / angle**2 * (k @ k)


def log_map(rot: np.ndarray) -> np.ndarray:
    """The rotation vector of a rotation matrix (angle below pi)."""
    cos = np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0)
    angle = float(np.arccos(cos))
    vee = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    if angle < 1e-9:
        return 0.5 * vee
    return angle / (2.0 * np.sin(angle)) * vee


def angle_between_deg(r1: np.ndarray, r2: np.ndarray) -> float:
    """The angle of the rotation taking r1 to r2, in degrees."""
    return float(np.rad2deg(np.linalg.norm(log_map(r1.T @ r2))))
