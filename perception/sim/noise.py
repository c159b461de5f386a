"""Depth-noise models of structured-light cameras: none, Blensor's Kinect, Nguyen et al. 2012.

- ``blensor``: the seed paper's simulator. Noise lives on the *disparity* ``d = f b / Z``
  (pixels): Gaussian with ``sigma_px``, an optional smooth "global" field, rounding to
  ``quantisation_px`` (1/8 px), then ``Z = f b / d``. The depth noise therefore grows as
  ``Z^2 sigma / (f b)``: with Blensor's f = 606.4 px and b = 0.075 m the paper's levels
  0.1, 0.16, 0.19 px are about 2.2, 3.5 and 4.2 mm at 1 m.
- ``nguyen``: Nguyen, Izadi, Lovell 2012 (Kinect v1): axial
  ``sigma_z = 0.0012 + 0.0019 (z - 0.4)^2`` m, plus ``0.0001/sqrt(z) theta^2/(pi/2 - theta)^2``
  above 60 degrees of incidence; lateral ``sigma_L = 0.8 + 0.035 theta/(pi/2 - theta)`` px
  (each pixel takes its depth from a neighbour at a Gaussian pixel offset).

Every model is seeded through the ``numpy.random.Generator`` it is given.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from perception.errors import DepthImageError

BLENSOR_FOCAL_PX = 4.73e-3 / 7.8e-6  # Blensor's Kinect: 4.73 mm lens, 7.8 um pixels


class NoiseConfig(BaseModel):
    """Which noise model and its parameters (pixels, metres, radians)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    model: Literal["none", "blensor", "nguyen"] = "blensor"
    sigma_px: float = Field(0.1, ge=0)
    """blensor: standard deviation of the disparity noise, pixels (the paper's 0.1 / 0.16 / 0.19)."""
    quantisation_px: float = Field(0.125, ge=0)
    """blensor: disparity step, pixels (0 = none)."""
    global_px: float = Field(0.0, ge=0)
    """blensor: standard deviation of the smooth global disparity offset field, pixels (0 = off)."""
    global_correlation_px: float = Field(40.0, gt=0)
    """blensor: correlation length of the global field, pixels."""
    focal_px: float = Field(BLENSOR_FOCAL_PX, gt=0)
    """Focal length that turns depth into disparity (Blensor's Kinect by default)."""
    baseline_m: float = Field(0.075, gt=0)
    max_incidence_rad: float = Field(math.radians(80.0), gt=0, le=math.pi / 2)
    """nguyen: steeper surfaces give no return (the model diverges at 90 degrees)."""


def depth_sigma_m(z_m: float | np.ndarray, config: NoiseConfig, incidence_rad=0.0) -> np.ndarray:
    """The model's standard deviation of depth at depth ``z_m`` (first order), metres."""
    z = np.asarray(z_m, dtype=np.float64)
    if config.model == "none":
        return np.zeros_like(z)
    if config.model == "blensor":
        s = math.hypot(config.sigma_px, config.global_px, config.quantisation_px / math.sqrt(12.0))
        return z**2 * s / (config.focal_px * config.baseline_m)
    return _nguyen_axial(z, np.asarray(incidence_rad, dtype=np.float64))


def _nguyen_axial(z: np.ndarray, theta: np.ndarray) -> np.ndarray:
    s = 0.0012 + 0.0019 * (z - 0.4) ** 2
    steep = theta > math.radians(60.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        extra = 0.0001 / np.sqrt(z) * theta**2 / (math.pi / 2 - theta) ** 2
    return np.where(steep, s + extra, s)


def _smooth_field(shape: tuple[int, int], correlation_px: float, rng: np.random.Generator) -> np.ndarray:
    """Zero-mean, unit-variance smooth random field (bicubic-upsampled coarse Gaussian noise)."""
    import cv2

    h, w = shape
    gh, gw = max(2, math.ceil(h / correlation_px) + 1), max(2, math.ceil(w / correlation_px) + 1)
    coarse = rng.standard_normal((gh, gw)).astype(np.float32)
    field = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
    return (field - field.mean()) / max(float(field.std()), 1e-12)


def apply_noise(
    depth: np.ndarray,
    config: NoiseConfig,
    rng: np.random.Generator,
    incidence_rad: np.ndarray | None = None,
) -> np.ndarray:
    """A noisy copy of a noise-free depth image.

    Args:
        depth: ``(H, W)`` metres, 0 = no return.
        config: the model and its parameters.
        rng: the generator all randomness comes from.
        incidence_rad: ``(H, W)`` incidence angle per pixel (the ``nguyen`` model uses it;
            taken as 0 when absent).

    Returns:
        ``(H, W)`` float32 metres, 0 = no return.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise DepthImageError(f"depth must be (H, W); got shape {depth.shape}")
    ok = np.isfinite(depth) & (depth > 0)
    if config.model == "none":
        return np.where(ok, depth, 0).astype(np.float32)
    if config.model == "blensor":
        return _blensor(depth, ok, config, rng)
    return _nguyen(depth, ok, config, rng, incidence_rad)


def _blensor(depth: np.ndarray, ok: np.ndarray, cfg: NoiseConfig, rng: np.random.Generator) -> np.ndarray:
    fb = cfg.focal_px * cfg.baseline_m
    z = depth[ok].astype(np.float64)
    d = fb / z + cfg.sigma_px * rng.standard_normal(z.size)
    if cfg.global_px > 0:
        d += cfg.global_px * _smooth_field(depth.shape, cfg.global_correlation_px, rng)[ok]
    if cfg.quantisation_px > 0:
        d = np.round(d / cfg.quantisation_px) * cfg.quantisation_px
    out = np.zeros(depth.shape, dtype=np.float32)
    with np.errstate(divide="ignore"):
        out[ok] = np.where(d > 0, fb / d, 0.0)  # a disparity pushed to <= 0 is no return
    return out


def _nguyen(depth, ok, cfg: NoiseConfig, rng: np.random.Generator, incidence_rad) -> np.ndarray:
    h, w = depth.shape
    theta = np.zeros(depth.shape) if incidence_rad is None else np.nan_to_num(np.asarray(incidence_rad, np.float64))
    ok = ok & (theta <= cfg.max_incidence_rad)
    # lateral: take each pixel's value from a neighbour at a Gaussian offset (edges move, planes stay)
    with np.errstate(divide="ignore"):
        sigma_l = 0.8 + 0.035 * theta / (math.pi / 2 - theta)
    v, u = np.mgrid[0:h, 0:w]
    su = np.clip(np.rint(u + sigma_l * rng.standard_normal((h, w))), 0, w - 1).astype(np.intp)
    sv = np.clip(np.rint(v + sigma_l * rng.standard_normal((h, w))), 0, h - 1).astype(np.intp)
    src_ok = ok[sv, su]
    z = np.where(src_ok, depth[sv, su], 0.0).astype(np.float64)
    t = theta[sv, su]
    z = z + _nguyen_axial(np.maximum(z, 1e-3), t) * rng.standard_normal((h, w))
    return np.where(src_ok & (z > 0), z, 0.0).astype(np.float32)
