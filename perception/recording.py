"""Recordings on disk: what a scan session writes and every tool reads (format of DESIGN.md).

A recording is a folder::

    meta.json       intrinsics, robot, depth scale, frame names, board, nominal hand-eye
    frames.jsonl    one JSON object per frame: index, time_s, q, T_world_base, depth file,
                    and when present the board image file and the tracker sample
    depth/NNNNNN.png  16-bit depth in units of depth_scale_m (millimetres by default), 0 = no return
    board/NNNNNN.png  8-bit board (IR / grey) images
    truth.json      simulator truth (hand-eye, true q, scene, board, tracker); only evaluation reads it
    truth/labels/NNNNNN.png  per-pixel scene labels of each frame (simulated recordings)

Depth is stored as ``round(depth / depth_scale_m)``: a recording round-trips exactly when the
depth is already on that grid, and to within half a unit otherwise.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from perception.camera import Intrinsics
from perception.errors import RecordingError
from perception.poses import is_rigid

FORMAT_VERSION = 1
_DEFAULT_FRAMES = {"base": "base_link", "flange": "flange", "camera": "camera_optical", "world": "world"}


@dataclass(frozen=True, eq=False)
class RecordingMeta:
    """What holds for every frame of a recording.

    Attributes:
        intrinsics: the depth camera.
        robot: the robot's name (``robot.load_robot`` takes it).
        joint_names: joint order of every ``q``.
        depth_scale_m: metres per unit of the depth PNGs (0.001: millimetres).
        frame_names: names of the base, flange, camera (and world) frames in the robot model.
        T_flange_camera_nominal: the nominal hand-eye transform (what CAD says), or None.
        board: the calibration board's description (``Checkerboard.to_dict()``), or None.
        extra: anything else worth keeping (sensor name, noise settings, ...).
    """

    intrinsics: Intrinsics
    robot: str
    joint_names: tuple[str, ...]
    depth_scale_m: float = 0.001
    frame_names: dict[str, str] = field(default_factory=lambda: dict(_DEFAULT_FRAMES))
    T_flange_camera_nominal: np.ndarray | None = None
    board: dict | None = None
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "format_version": FORMAT_VERSION,
            "intrinsics": self.intrinsics.to_dict(),
            "robot": self.robot,
            "joint_names": list(self.joint_names),
            "depth_scale_m": self.depth_scale_m,
            "frame_names": dict(self.frame_names),
            "T_flange_camera_nominal": None
            if self.T_flange_camera_nominal is None
            else np.asarray(self.T_flange_camera_nominal).tolist(),
            "board": self.board,
            "extra": self.extra,
        }

    @classmethod
    def from_dict(cls, d: dict) -> RecordingMeta:
        T = d.get("T_flange_camera_nominal")
        return cls(
            intrinsics=Intrinsics.from_dict(d["intrinsics"]),
            robot=d["robot"],
            joint_names=tuple(d["joint_names"]),
            depth_scale_m=float(d["depth_scale_m"]),
            frame_names=dict(d.get("frame_names", _DEFAULT_FRAMES)),
            T_flange_camera_nominal=None if T is None else np.array(T, dtype=np.float64),
            board=d.get("board"),
            extra=d.get("extra", {}),
        )


@dataclass(frozen=True, eq=False)
class TrackerRecord:
    """A tracker sample as stored with a frame."""

    time_s: float
    T_tracker_flange_marker: np.ndarray
    T_tracker_board_marker: np.ndarray | None


@dataclass(frozen=True, eq=False)
class FrameRecord:
    """One frame of a recording; images load on demand.

    Attributes:
        index: frame number (0, 1, ...).
        time_s: capture time, seconds.
        q: ``(n,)`` joint positions measured at capture (encoder readings), radians.
        T_world_base: the arm base's pose (identity when the base did not move).
        depth_file, board_file: paths relative to the recording folder (board: None if absent).
        tracker: the tracker sample, or None.
    """

    index: int
    time_s: float
    q: np.ndarray
    T_world_base: np.ndarray
    depth_file: str
    board_file: str | None = None
    tracker: TrackerRecord | None = None
    root: Path | None = field(default=None, repr=False)
    depth_scale_m: float = 0.001

    def load_depth(self) -> np.ndarray:
        """``(H, W)`` float32 metres, 0 = no return."""
        raw = _read_png(self._path(self.depth_file), np.uint16)
        return (raw.astype(np.float64) * self.depth_scale_m).astype(np.float32)

    def load_board_image(self) -> np.ndarray | None:
        """``(H, W)`` uint8, or None if the frame has no board image."""
        return None if self.board_file is None else _read_png(self._path(self.board_file), np.uint8)

    def _path(self, rel: str) -> Path:
        if self.root is None:
            raise RecordingError("this frame record is not attached to a recording folder")
        return self.root / rel


def _read_png(path: Path, dtype) -> np.ndarray:
    import cv2

    if not path.is_file():
        raise RecordingError(f"missing image {path}")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != dtype or img.ndim != 2:
        raise RecordingError(f"{path} is not a single-channel {np.dtype(dtype).name} PNG")
    return img


def _pose_list(T: np.ndarray) -> list:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise RecordingError(f"a pose must be 4x4; got shape {T.shape}")
    return T.tolist()


class RecordingWriter:
    """Writes a recording folder frame by frame (``meta.json`` first, ``frames.jsonl`` appended).

    Use as a context manager, or call :meth:`close`. ``overwrite`` replaces a recording in the
    folder: its frames, truth and ``calibration.json`` go; other files stay.

    Raises:
        RecordingError: if the folder already holds a recording and ``overwrite`` is False.
    """

    def __init__(self, root: str | Path, meta: RecordingMeta, overwrite: bool = False):
        self.root = Path(root)
        self.meta = meta
        if (self.root / "frames.jsonl").exists():
            if not overwrite:
                raise RecordingError(
                    f"{self.root} already holds a recording (replace it with scan --overwrite, or overwrite=True)"
                )
            import shutil

            for sub in ("depth", "board", "truth"):  # the format's own folders: no stale frames survive
                shutil.rmtree(self.root / sub, ignore_errors=True)
            # the old recording's calibration (read by parse and plan) need not hold for the new one
            (self.root / "calibration.json").unlink(missing_ok=True)
        (self.root / "depth").mkdir(parents=True, exist_ok=True)
        (self.root / "meta.json").write_text(json.dumps(meta.to_dict(), indent=2) + "\n")
        (self.root / "truth.json").unlink(missing_ok=True)
        self._frames = (self.root / "frames.jsonl").open("w")
        self._count = 0

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def add(
        self,
        depth: np.ndarray,
        q: np.ndarray,
        time_s: float,
        T_world_base: np.ndarray | None = None,
        board_image: np.ndarray | None = None,
        tracker: Any | None = None,
    ) -> int:
        """Append one frame; returns its index.

        Args:
            depth: ``(H, W)`` float metres (0 = no return), the intrinsics' size.
            q: joint positions measured at capture.
            time_s: capture time.
            T_world_base: the base's pose (identity if omitted).
            board_image: ``(H, W)`` uint8 board image, if any.
            tracker: a tracker sample (``time_s``, ``T_tracker_flange_marker``,
                ``T_tracker_board_marker``), if any.
        """
        import cv2

        depth = np.asarray(depth)
        if depth.shape != self.meta.intrinsics.shape:
            raise RecordingError(
                f"depth shape {depth.shape} != intrinsics (height, width) {self.meta.intrinsics.shape}"
            )
        units = np.rint(np.nan_to_num(depth.astype(np.float64), nan=0.0) / self.meta.depth_scale_m)
        if units.max(initial=0) > 65535 or units.min(initial=0) < 0:
            raise RecordingError(
                f"depth outside [0, {65535 * self.meta.depth_scale_m:.1f}] m cannot be stored at "
                f"depth_scale_m={self.meta.depth_scale_m}"
            )
        i = self._count
        rel = f"depth/{i:06d}.png"
        if not cv2.imwrite(str(self.root / rel), units.astype(np.uint16)):
            raise RecordingError(f"could not write {self.root / rel}")
        q = np.asarray(q, dtype=np.float64).reshape(-1)
        if q.size != len(self.meta.joint_names):
            raise RecordingError(
                f"q has {q.size} values; the recording's robot has {len(self.meta.joint_names)} joints"
            )
        line: dict[str, Any] = {
            "index": i,
            "time_s": float(time_s),
            "q": q.tolist(),
            "T_world_base": _pose_list(np.eye(4) if T_world_base is None else T_world_base),
            "depth": rel,
        }
        if board_image is not None:
            img = np.asarray(board_image)
            if img.dtype != np.uint8 or img.ndim != 2:
                raise RecordingError(f"board image must be (H, W) uint8; got {img.dtype} {img.shape}")
            (self.root / "board").mkdir(exist_ok=True)
            brel = f"board/{i:06d}.png"
            cv2.imwrite(str(self.root / brel), img)
            line["board"] = brel
        if tracker is not None:
            line["tracker"] = {
                "time_s": float(tracker.time_s),
                "T_tracker_flange_marker": _pose_list(tracker.T_tracker_flange_marker),
                "T_tracker_board_marker": None
                if tracker.T_tracker_board_marker is None
                else _pose_list(tracker.T_tracker_board_marker),
            }
        self._frames.write(json.dumps(line) + "\n")
        self._frames.flush()
        self._count += 1
        return i

    def write_truth(self, truth: dict) -> None:
        """Store the simulator's truth (JSON-able; numpy arrays are converted) in ``truth.json``."""
        write_truth(self.root, truth)

    def close(self) -> None:
        if not self._frames.closed:
            self._frames.close()


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        raise RecordingError(f"truth holds a non-finite number ({x}); JSON cannot store it")
    return x


def write_truth(root: str | Path, truth: dict) -> None:
    """Write ``truth.json`` (the simulator's truth: only evaluation reads it)."""
    Path(root, "truth.json").write_text(json.dumps(_jsonable(truth), indent=1) + "\n")


def write_truth_image(root: str | Path, kind: str, index: int, image: np.ndarray) -> str:
    """Store a per-frame truth image (e.g. ``kind="labels"``, int labels < 65536) as 16-bit PNG
    ``truth/<kind>/NNNNNN.png``; returns its path relative to the recording (for ``truth.json``)."""
    import cv2

    img = np.asarray(image)
    if (
        img.ndim != 2
        or not np.issubdtype(img.dtype, np.integer)
        or img.min(initial=0) < 0
        or img.max(initial=0) > 65535
    ):
        raise RecordingError(f"a truth image must be (H, W) integers in [0, 65535]; got {img.dtype} {img.shape}")
    rel = f"truth/{kind}/{index:06d}.png"
    Path(root, rel).parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(Path(root, rel)), img.astype(np.uint16)):
        raise RecordingError(f"could not write {Path(root, rel)}")
    return rel


def read_truth_image(root: str | Path, rel: str) -> np.ndarray:
    """A truth image written by :func:`write_truth_image`, as int32."""
    return _read_png(Path(root, rel), np.uint16).astype(np.int32)


def read_truth(root: str | Path) -> dict:
    """Read ``truth.json``. Raises RecordingError if the recording has none (e.g. a real one)."""
    p = Path(root, "truth.json")
    if not p.is_file():
        raise RecordingError(f"{root} has no truth.json (only simulated recordings do)")
    return json.loads(p.read_text())


@dataclass(frozen=True, eq=False)
class Recording:
    """A recording read from disk: its meta data and its frames (images load on demand)."""

    root: Path
    meta: RecordingMeta
    frames: tuple[FrameRecord, ...]

    def __len__(self) -> int:
        return len(self.frames)

    def has_truth(self) -> bool:
        return (self.root / "truth.json").is_file()


def read_recording(root: str | Path) -> Recording:
    """Open a recording folder.

    Raises:
        FileNotFoundError: if the folder does not exist.
        RecordingError: if ``meta.json`` or ``frames.jsonl`` is missing or malformed.
    """
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"recording folder not found: {root}")
    try:
        meta = RecordingMeta.from_dict(json.loads((root / "meta.json").read_text()))
    except FileNotFoundError:
        raise RecordingError(f"{root} has no meta.json: not a recording") from None
    except KeyError as e:
        raise RecordingError(f"{root / 'meta.json'} is malformed: it has no {e} entry") from None
    except (TypeError, ValueError) as e:
        raise RecordingError(f"{root / 'meta.json'} is malformed: {e}") from None
    path = root / "frames.jsonl"
    if not path.is_file():
        raise RecordingError(f"{root} has no frames.jsonl: not a recording")
    frames = []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            tr = d.get("tracker")
            frames.append(
                FrameRecord(
                    index=int(d["index"]),
                    time_s=float(d["time_s"]),
                    q=np.array(d["q"], dtype=np.float64),
                    T_world_base=np.array(d.get("T_world_base", np.eye(4).tolist()), dtype=np.float64),
                    depth_file=d["depth"],
                    board_file=d.get("board"),
                    tracker=None
                    if tr is None
                    else TrackerRecord(
                        float(tr["time_s"]),
                        np.array(tr["T_tracker_flange_marker"], dtype=np.float64),
                        None
                        if tr.get("T_tracker_board_marker") is None
                        else np.array(tr["T_tracker_board_marker"], dtype=np.float64),
                    ),
                    root=root,
                    depth_scale_m=meta.depth_scale_m,
                )
            )
        except (KeyError, TypeError, ValueError) as e:
            raise RecordingError(f"{path}:{n} is not a valid frame line: {e}") from None
        q, T = frames[-1].q, frames[-1].T_world_base
        if q.ndim != 1 or q.shape != frames[0].q.shape or not np.isfinite(q).all():
            raise RecordingError(
                f"{path}:{n}: q must be {len(frames[0].q)} finite joint positions like the first frame's; got {d['q']}"
            )
        if not is_rigid(T):
            raise RecordingError(f"{path}:{n}: T_world_base must be a rigid 4 x 4 pose (a rotation and a translation)")
    return Recording(root, meta, tuple(frames))
