"""Point-cloud files: PCL's PCD (ascii, binary, binary_compressed) and PLY (ascii, binary).

Organised clouds keep their NaN points (``Cloud.points`` has ``width * height`` rows), so
pixel structure and per-point fields such as mOSD's ``label`` stay aligned.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from perception.errors import CloudFileError
from perception.filters import finite_rows

__all__ = ["Cloud", "lzf_compress_literal", "lzf_decompress", "read_cloud", "write_pcd", "write_ply"]

_PCD_TYPES = {
    ("F", 4): "f4",
    ("F", 8): "f8",
    ("U", 1): "u1",
    ("U", 2): "u2",
    ("U", 4): "u4",
    ("U", 8): "u8",
    ("I", 1): "i1",
    ("I", 2): "i2",
    ("I", 4): "i4",
    ("I", 8): "i8",
}
_PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}


@dataclass(frozen=True)
class Cloud:
    """A cloud read from a file.

    Attributes:
        points: (N, 3) float64 x, y, z in the file's frame, metres; NaN rows for invalid points of
            organised clouds.
        fields: every other per-point field by name (e.g. ``label``, ``rgba``, ``normal_x``), (N,) arrays.
        width, height: organisation of the cloud (height 1 when unorganised).
        viewpoint: (7,) PCD VIEWPOINT (tx ty tz qw qx qy qz), identity for PLY.
    """

    points: np.ndarray
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    width: int = 0
    height: int = 1
    viewpoint: np.ndarray = field(default_factory=lambda: np.array([0, 0, 0, 1, 0, 0, 0], float))

    @property
    def finite(self) -> np.ndarray:
        """(N,) bool, rows whose x, y and z are all finite."""
        return finite_rows(self.points)

    @property
    def viewpoint_position(self) -> np.ndarray:
        """(3,) sensor origin recorded in the file, in the cloud's frame."""
        return np.asarray(self.viewpoint[:3], float)

    @property
    def point_viewpoints(self) -> np.ndarray | None:
        """(N, 3) each point's sensor position (PCL's ``vp_x vp_y vp_z`` fields, as a fused multi-view
        cloud holds them), or None when the file has none."""
        if not all(k in self.fields for k in ("vp_x", "vp_y", "vp_z")):
            return None
        return np.column_stack([self.fields[k] for k in ("vp_x", "vp_y", "vp_z")]).astype(np.float64)

    @property
    def sensors(self) -> np.ndarray:
        """What to parse the cloud with as its viewpoint: :attr:`point_viewpoints` when the file has
        them, else :attr:`viewpoint_position` (a PLY without them: the frame's origin)."""
        per_point = self.point_viewpoints
        return self.viewpoint_position if per_point is None else per_point

    def without_depth_edges(self, rel_jump: float = 0.01) -> Cloud:
        """The cloud with its points at depth discontinuities set to NaN (organised clouds only).

        The points of :func:`perception.depth.depth_edges` of the range image (silhouette pixels
        mix both surfaces). Rows stay where they were, so fields stay aligned. An unorganised
        cloud is returned as it is.
        """
        from perception.depth import depth_edges

        if self.height <= 1:
            return self
        r = np.linalg.norm(self.points - self.viewpoint_position, axis=1).reshape(self.height, self.width)
        points = self.points.copy()
        points[depth_edges(r, rel_jump).reshape(-1)] = np.nan
        return Cloud(points, self.fields, self.width, self.height, self.viewpoint)


def lzf_decompress(data: bytes, out_len: int) -> bytes:
    """Decompress an LZF stream (liblzf format, as PCL's binary_compressed uses).

    The loop runs over compressed tokens (literal runs and back references), each copied by
    slicing, not over bytes.

    Raises:
        CloudFileError: when the stream is corrupt or does not decode to ``out_len`` bytes.
    """
    out = bytearray(out_len)
    mv = memoryview(data)
    ip, op, n = 0, 0, len(data)
    try:
        while ip < n:
            ctrl = data[ip]
            ip += 1
            if ctrl < 32:  # literal run of ctrl + 1 bytes
                ln = ctrl + 1
                if op + ln > out_len or ip + ln > n:
                    raise CloudFileError(f"corrupt LZF stream: literal run past the end at byte {ip}")
                out[op : op + ln] = mv[ip : ip + ln]
                ip += ln
                op += ln
                continue
            ln = ctrl >> 5
            ref = op - ((ctrl & 0x1F) << 8) - 1
            if ln == 7:
                ln += data[ip]
                ip += 1
            ref -= data[ip]
            ip += 1
            ln += 2
            if ref < 0 or op + ln > out_len:
                raise CloudFileError(f"corrupt LZF stream: back reference out of range at byte {ip}")
            if ref + ln <= op:
                out[op : op + ln] = out[ref : ref + ln]
            else:  # overlapping copy repeats the last (op - ref) bytes
                chunk = bytes(out[ref:op])
                out[op : op + ln] = (chunk * (-(-ln // len(chunk))))[:ln]
            op += ln
    except IndexError as e:
        raise CloudFileError("corrupt LZF stream: truncated token") from e
    if op != out_len:
        raise CloudFileError(f"LZF stream decoded to {op} bytes, header says {out_len}")
    return bytes(out)


def lzf_compress_literal(data: bytes) -> bytes:
    """A valid LZF stream made of literal runs only (no compression), for writing test files."""
    chunks = []
    for i in range(0, len(data), 32):
        piece = data[i : i + 32]
        chunks.append(bytes([len(piece) - 1]) + piece)
    return b"".join(chunks)


def _pcd_header(raw: bytes, path: Path) -> tuple[dict[str, list[str]], int]:
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise CloudFileError(f"{path}: PCD header has no DATA line")
        line = raw[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        header[key.upper()] = values
        if key.upper() == "DATA":
            return header, pos


def _read_pcd(path: Path) -> Cloud:
    raw = path.read_bytes()
    header, pos = _pcd_header(raw, path)
    try:
        names = header["FIELDS"]
        sizes = [int(s) for s in header["SIZE"]]
        types = header["TYPE"]
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(names))]
        width = int(header["WIDTH"][0])
        height = int(header.get("HEIGHT", ["1"])[0])
        n = int(header.get("POINTS", [str(width * height)])[0])
        kind = header["DATA"][0].lower()
        viewpoint = np.array([float(v) for v in header.get("VIEWPOINT", "0 0 0 1 0 0 0".split())])
    except (KeyError, ValueError, IndexError) as e:
        raise CloudFileError(f"{path}: bad PCD header ({e!r}); needs FIELDS, SIZE, TYPE, WIDTH, DATA") from e
    if not (len(names) == len(sizes) == len(types) == len(counts)):
        raise CloudFileError(f"{path}: FIELDS, SIZE, TYPE and COUNT have different lengths")
    dtypes = []
    for name, size, typ, count in zip(names, sizes, types, counts, strict=True):
        code = _PCD_TYPES.get((typ.upper(), size))
        if code is None:
            raise CloudFileError(f"{path}: field {name!r} has unsupported TYPE {typ} SIZE {size}")
        dtypes.append((name, "<" + code, (count,) if count > 1 else ()))
    if kind == "ascii":
        text = raw[pos:].decode("ascii", errors="replace")
        flat = np.array(text.split(), dtype=np.float64)
        ncol = sum(counts)
        if flat.size != n * ncol:
            raise CloudFileError(f"{path}: ascii data has {flat.size} values, expected {n} x {ncol}")
        table = flat.reshape(n, ncol)
        cols, c = {}, 0
        for (name, code, shape), count in zip(dtypes, counts, strict=True):
            cols[name] = table[:, c : c + count].astype(code).reshape((n, *shape))
            c += count
    elif kind == "binary":
        dt = np.dtype([(nm, code, shape) for nm, code, shape in dtypes])
        if len(raw) - pos < n * dt.itemsize:
            raise CloudFileError(f"{path}: binary data truncated ({len(raw) - pos} < {n * dt.itemsize} bytes)")
        rec = np.frombuffer(raw, dtype=dt, count=n, offset=pos)
        cols = {nm: rec[nm] for nm, _, _ in dtypes}
    elif kind == "binary_compressed":
        if len(raw) - pos < 8:
            raise CloudFileError(f"{path}: binary_compressed data has no size header")
        csize, usize = struct.unpack("<II", raw[pos : pos + 8])
        data = lzf_decompress(raw[pos + 8 : pos + 8 + csize], usize)
        # PCL stores compressed data field by field (structure of arrays).
        cols, off = {}, 0
        for (name, code, shape), count in zip(dtypes, counts, strict=True):
            nbytes = n * np.dtype(code).itemsize * count
            if off + nbytes > len(data):
                raise CloudFileError(f"{path}: compressed data too short for field {name!r}")
            cols[name] = np.frombuffer(data, dtype=code, count=n * count, offset=off).reshape((n, *shape))
            off += nbytes
    else:
        raise CloudFileError(f"{path}: DATA {kind!r} unsupported; valid: ascii, binary, binary_compressed")
    return _make_cloud(cols, path, width, height if width * height == n else 1, viewpoint)


def _make_cloud(cols: dict[str, np.ndarray], path: Path, width: int, height: int, viewpoint: np.ndarray) -> Cloud:
    if not {"x", "y", "z"} <= cols.keys():
        raise CloudFileError(f"{path}: no x, y, z fields (has {sorted(cols)})")
    pts = np.column_stack([cols["x"], cols["y"], cols["z"]]).astype(np.float64)
    fields = {k: np.array(v) for k, v in cols.items() if k not in ("x", "y", "z", "_")}
    return Cloud(points=pts, fields=fields, width=width or len(pts), height=height, viewpoint=viewpoint)


def _read_ply(path: Path) -> Cloud:
    raw = path.read_bytes()
    end = raw.find(b"end_header")
    if not raw.startswith(b"ply") or end < 0:
        raise CloudFileError(f"{path}: not a PLY file (no 'ply' magic or 'end_header')")
    pos = raw.index(b"\n", end) + 1
    lines = raw[:end].decode("ascii", errors="replace").splitlines()
    fmt = None
    elements: list[tuple[str, int, list[tuple[str, str]]]] = []
    for line in lines[1:]:
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "format":
            fmt = tok[1]
        elif tok[0] == "element":
            elements.append((tok[1], int(tok[2]), []))
        elif tok[0] == "property":
            if not elements:
                raise CloudFileError(f"{path}: property before any element")
            if tok[1] == "list":
                if elements[-1][0] == "vertex":
                    raise CloudFileError(f"{path}: list properties on vertices are unsupported")
                elements[-1][2].append((tok[-1], "list:" + tok[2] + ":" + tok[3]))
            else:
                if tok[1] not in _PLY_TYPES:
                    raise CloudFileError(f"{path}: PLY type {tok[1]!r} unsupported")
                elements[-1][2].append((tok[2], _PLY_TYPES[tok[1]]))
    if not elements or elements[0][0] != "vertex":
        raise CloudFileError(f"{path}: the first PLY element must be 'vertex'")
    _, n, props = elements[0]
    if fmt == "ascii":
        text = raw[pos:].decode("ascii", errors="replace").split("\n", n)
        table = np.array(" ".join(text[:n]).split(), dtype=np.float64).reshape(n, len(props))
        cols = {nm: table[:, i].astype(code) for i, (nm, code) in enumerate(props)}
    elif fmt in ("binary_little_endian", "binary_big_endian"):
        order = "<" if fmt == "binary_little_endian" else ">"
        dt = np.dtype([(nm, order + code) for nm, code in props])
        if len(raw) - pos < n * dt.itemsize:
            raise CloudFileError(f"{path}: PLY vertex data truncated")
        rec = np.frombuffer(raw, dtype=dt, count=n, offset=pos)
        cols = {nm: rec[nm].astype(rec[nm].dtype.newbyteorder("=")) for nm, _ in props}
    else:
        raise CloudFileError(
            f"{path}: PLY format {fmt!r} unsupported; valid: ascii, binary_little_endian, binary_big_endian"
        )
    if "nx" in cols:
        cols["normal_x"], cols["normal_y"], cols["normal_z"] = cols.pop("nx"), cols.pop("ny"), cols.pop("nz")
    return _make_cloud(cols, path, n, 1, np.array([0, 0, 0, 1, 0, 0, 0], float))


def read_cloud(path: str | Path) -> Cloud:
    """Read a ``.pcd`` or ``.ply`` file.

    Raises:
        FileNotFoundError: when the file does not exist.
        CloudFileError: for an unknown extension or a malformed file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such cloud file: {path}")
    suffix = path.suffix.lower()
    readers = {".pcd": _read_pcd, ".ply": _read_ply}
    if suffix not in readers:
        raise CloudFileError(f"{path}: unknown cloud extension {suffix!r}; valid: .pcd, .ply")
    try:
        return readers[suffix](path)
    except CloudFileError:
        raise
    except (ValueError, IndexError, KeyError) as e:  # a body that does not parse as its header says
        raise CloudFileError(f"{path}: malformed {suffix[1:].upper()} data ({e})") from None


def write_pcd(
    path: str | Path,
    points: np.ndarray,
    fields: dict[str, np.ndarray] | None = None,
    data: str = "binary",
    width: int | None = None,
    height: int = 1,
) -> None:
    """Write a PCD file (float32 x, y, z plus optional scalar fields) as ascii, binary or binary_compressed.

    binary_compressed is written with literal-only LZF runs (valid, not smaller): enough for tests
    and exchange, PCL and Open3D read it.
    """
    points = np.asarray(points, np.float64)
    cols = {"x": points[:, 0].astype("<f4"), "y": points[:, 1].astype("<f4"), "z": points[:, 2].astype("<f4")}
    for k, v in (fields or {}).items():
        v = np.asarray(v)
        cols[k] = v.astype("<" + v.dtype.str[1:]) if v.dtype.kind in "fiu" else v
    codes = {"f": "F", "u": "U", "i": "I"}
    n = len(points)
    width = n if width is None else width
    head = [
        "# .PCD v0.7",
        "VERSION 0.7",
        "FIELDS " + " ".join(cols),
        "SIZE " + " ".join(str(v.dtype.itemsize) for v in cols.values()),
        "TYPE " + " ".join(codes[v.dtype.kind] for v in cols.values()),
        "COUNT " + " ".join("1" for _ in cols),
        f"WIDTH {width}",
        f"HEIGHT {height}",
        "VIEWPOINT 0 0 0 1 0 0 0",
        f"POINTS {n}",
        f"DATA {data}",
    ]
    out = ("\n".join(head) + "\n").encode()
    if data == "ascii":
        table = np.column_stack([v.astype(np.float64) for v in cols.values()])
        body = "\n".join(" ".join(repr(float(x)) if np.isfinite(x) else "nan" for x in row) for row in table)
        out += (body + "\n").encode()
    elif data == "binary":
        rec = np.empty(n, dtype=[(k, v.dtype) for k, v in cols.items()])
        for k, v in cols.items():
            rec[k] = v
        out += rec.tobytes()
    elif data == "binary_compressed":
        soa = b"".join(v.tobytes() for v in cols.values())
        comp = lzf_compress_literal(soa)
        out += struct.pack("<II", len(comp), len(soa)) + comp
    else:
        raise CloudFileError(f"PCD data {data!r} unsupported; valid: ascii, binary, binary_compressed")
    Path(path).write_bytes(out)


def write_ply(
    path: str | Path, points: np.ndarray, normals: np.ndarray | None = None, viewpoints: np.ndarray | None = None
) -> None:
    """Write a binary little-endian PLY of float64 points (and float32 normals when given).

    ``viewpoints``: (N, 3) the position of the sensor that saw each point, written as PCL's
    per-point viewpoint fields ``vp_x vp_y vp_z`` (read back as :attr:`Cloud.point_viewpoints`).
    """
    points = np.asarray(points, np.float64)
    props = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    if normals is not None:
        props += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    if viewpoints is not None:
        props += [("vp_x", "<f8"), ("vp_y", "<f8"), ("vp_z", "<f8")]
    rec = np.empty(len(points), dtype=props)
    rec["x"], rec["y"], rec["z"] = points.T
    if normals is not None:
        rec["nx"], rec["ny"], rec["nz"] = np.asarray(normals, np.float32).T
    if viewpoints is not None:
        rec["vp_x"], rec["vp_y"], rec["vp_z"] = np.asarray(viewpoints, np.float64).reshape(points.shape).T
    names = {"<f8": "double", "<f4": "float"}
    head = ["ply", "format binary_little_endian 1.0", f"element vertex {len(points)}"]
    head += [f"property {names[c]} {nm}" for nm, c in props] + ["end_header"]
    Path(path).write_bytes(("\n".join(head) + "\n").encode() + rec.tobytes())
