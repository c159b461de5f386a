"""Camera views around a target: look-at poses, candidate sampling, and a diverse reachable selection.

The robot stays out of this module: reachability comes in as a callable (the wiring passes
``robot.ik`` on the camera frame), so the scan tool and the next-best-view planner share it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from perception.errors import PerceptionError


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0), roll_rad: float = 0.0) -> np.ndarray:
    """``T_base_camera`` of an optical frame (x right, y down, z forward) at ``eye`` looking at ``target``.

    The image's "up" (-y) is as close to ``up`` as the view direction allows, then the camera
    is rolled by ``roll_rad`` about its optical axis.

    Raises:
        PerceptionError: if eye and target coincide, or the view direction is parallel to ``up``.
    """
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    z = target - eye
    n = np.linalg.norm(z)
    if n < 1e-9:
        raise PerceptionError("look_at: eye and target coincide")
    z /= n
    x = np.cross(z, up)  # with y = z x x, -y points along up's component normal to z
    if np.linalg.norm(x) < 1e-9:
        raise PerceptionError("look_at: view direction is parallel to the up vector; give another up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    T = np.eye(4)
    T[:3, 0] = c * x + s * y
    T[:3, 1] = -s * x + c * y
    T[:3, 2] = z
    T[:3, 3] = eye
    return T


def sample_view_poses(
    target: np.ndarray,
    n: int,
    rng: np.random.Generator,
    distance_m: tuple[float, float] = (0.5, 0.65),
    elevation_rad: tuple[float, float] = (math.radians(50), math.radians(85)),
    azimuth_rad: tuple[float, float] = (-math.pi, math.pi),
    roll_rad: tuple[float, float] = (-math.radians(45), math.radians(45)),
) -> np.ndarray:
    """``(n, 4, 4)`` camera poses looking at ``target`` from a spherical shell segment.

    Elevation is measured up from the horizontal plane through the target; azimuth about the
    base z axis from +x (so azimuth pi puts the camera between the base and a target on +x).
    """
    u = rng.random((n, 4))
    d = distance_m[0] + u[:, 0] * (distance_m[1] - distance_m[0])
    el = elevation_rad[0] + u[:, 1] * (elevation_rad[1] - elevation_rad[0])
    az = azimuth_rad[0] + u[:, 2] * (azimuth_rad[1] - azimuth_rad[0])
    roll = roll_rad[0] + u[:, 3] * (roll_rad[1] - roll_rad[0])
    target = np.asarray(target, dtype=np.float64)
    eyes = target + d[:, None] * np.stack((np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)), axis=1)
    z = (target - eyes) / d[:, None]
    # image up towards +z; looking (nearly) straight down, away from the azimuth's direction instead
    up = np.where(
        (el > math.radians(89))[:, None],
        np.stack((-np.cos(az), -np.sin(az), np.zeros(n)), axis=1),
        np.array([0.0, 0.0, 1.0]),
    )
    x = np.cross(z, up)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    c, s = np.cos(roll)[:, None], np.sin(roll)[:, None]
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 0] = c * x + s * y
    T[:, :3, 1] = -s * x + c * y
    T[:, :3, 2] = z
    T[:, :3, 3] = eyes
    return T


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle of the rotation between two rotation matrices, radians."""
    c = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(math.acos(min(1.0, max(-1.0, c))))


@dataclass(frozen=True, eq=False)
class View:
    """A reachable view: the camera pose aimed for and the joint positions that reach it."""

    T_base_camera: np.ndarray
    q: np.ndarray


def select_views(
    candidates: np.ndarray,
    reach: Callable[[np.ndarray, np.ndarray | None], np.ndarray | None],
    n: int,
    q_start: np.ndarray | None = None,
) -> list[View]:
    """Pick ``n`` reachable, mutually diverse views from candidate camera poses.

    Greedy farthest-point selection: each next view is the reachable candidate whose
    orientation differs most (smallest rotation angle to any chosen view, maximised) from
    those already chosen, with position as the tie-breaker; so the set rotates about several
    non-parallel axes, as hand-eye calibration needs.

    Args:
        candidates: ``(K, 4, 4)`` camera poses.
        reach: ``reach(T_base_camera, q_seed) -> q`` or None if unreachable (e.g. IK on the
            camera frame, success and limits checked).
        n: number of views wanted.
        q_start: seed for the first IK query.

    Raises:
        PerceptionError: if fewer than ``n`` candidates are reachable.
    """
    candidates = np.asarray(candidates, dtype=np.float64)
    qs: list[np.ndarray | None] = [None] * len(candidates)
    reachable = []
    q_seed = q_start
    for k, T in enumerate(candidates):
        q = reach(T, q_seed)
        if q is not None:
            qs[k] = q
            reachable.append(k)
    if len(reachable) < n:
        raise PerceptionError(
            f"only {len(reachable)} of {len(candidates)} candidate views are reachable, {n} wanted: "
            "widen the distance/elevation ranges or move the target closer to the arm"
        )
    R = candidates[reachable, :3, :3]
    P = candidates[reachable, :3, 3]
    # start from the view nearest to the candidates' mean direction (a central view)
    mean_z = R[:, :, 2].mean(axis=0)
    chosen = [int(np.argmax(R[:, :, 2] @ mean_z))]
    ang = np.full(len(reachable), np.inf)
    dist = np.full(len(reachable), np.inf)
    while len(chosen) < n:
        last = chosen[-1]
        cos = (np.einsum("kij,ij->k", R, R[last]) - 1.0) / 2.0
        ang = np.minimum(ang, np.arccos(np.clip(cos, -1.0, 1.0)))
        dist = np.minimum(dist, np.linalg.norm(P - P[last], axis=1))
        score = ang + 0.1 * dist  # radians plus metres / 10: orientation first
        score[chosen] = -np.inf
        chosen.append(int(np.argmax(score)))
    return [View(candidates[reachable[i]], np.asarray(qs[reachable[i]])) for i in chosen]
