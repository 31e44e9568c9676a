"""C3D files (markers and force plates) through ezc3d, into a :class:`~.trial.Trial`.

A C3D says what it holds in its 512-byte header (point count, analog values per frame, first and
last frame, data start, sample rates) and again in its parameters (``POINT:RATE``,
``ANALOG:RATE``, ``ANALOG:USED``, ``FORCE_PLATFORM:USED``, ``FORCE_PLATFORM:CHANNEL``).
:func:`read_c3d_header` reads the header itself, because ezc3d quietly shortens a cut file to the
frames it holds (and rewrites its header and ``POINT:FRAMES`` to match); :func:`read_c3d` checks
the file's size against the header and the parameters against the header and against each
other, and an inconsistent or truncated file is an :class:`InputError` naming the file and what
disagrees.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import ezc3d
import numpy as np

from ...errors import InputError
from .trial import (
    _LENGTH_TO_M,
    _MOMENT_TO_NM,
    Trial,
    _assemble,
    _check_finite,
    _existing,
    _rate,
    _unit_scale,
)

__all__ = ["C3DHeader", "read_c3d_header", "check_c3d", "read_c3d"]

_BLOCK = 512
# Processor type, byte 4 of the first parameter block: how numbers are stored.
_PROCESSORS = {84: "intel", 85: "dec", 86: "mips"}
# Records longer than this many frames do not fit the header's 16-bit frame words; their
# frame count is in the parameters, which ezc3d may have rewritten: no size check then.
_HEADER_MAX_FRAME = 0xFFFF


@dataclass(frozen=True)
class C3DHeader:
    """What a C3D file's header says it holds.

    Attributes
    ----------
    n_points:
        3-D points (markers) per frame.
    analog_per_frame:
        Analog values per 3-D frame (channels x samples per frame).
    first_frame, last_frame:
        First and last frame numbers (1-based, inclusive).
    scale:
        Point scale factor; negative means the data are 4-byte floats, else 2-byte integers.
    data_start_block:
        512-byte block (1-based) where the data start.
    analog_samples_per_frame:
        Analog samples per channel per 3-D frame.
    frame_rate_hz:
        3-D frame rate, Hz.
    processor:
        ``"intel"``, ``"dec"`` or ``"mips"`` (byte order and float format).
    file_size_bytes:
        Size of the file, bytes.
    """

    n_points: int
    analog_per_frame: int
    first_frame: int
    last_frame: int
    scale: float
    data_start_block: int
    analog_samples_per_frame: int
    frame_rate_hz: float
    processor: str
    file_size_bytes: int

    @property
    def n_frames(self) -> int:
        """Frames the header promises."""
        return self.last_frame - self.first_frame + 1

    @property
    def n_analog_channels(self) -> int:
        """Analog channels the header implies (0 without analog data)."""
        return self.analog_per_frame // self.analog_samples_per_frame if self.analog_samples_per_frame else 0

    @property
    def frame_bytes(self) -> int:
        """Bytes of one frame of data (points with their residual word, then the analog values)."""
        return (4 * self.n_points + self.analog_per_frame) * (4 if self.scale < 0 else 2)

    @property
    def expected_size_bytes(self) -> int:
        """Least file size that holds every promised frame."""
        return (self.data_start_block - 1) * _BLOCK + self.n_frames * self.frame_bytes


def _float(raw: bytes, processor: str) -> float:
    if processor == "mips":
        return struct.unpack(">f", raw)[0]
    if processor == "dec":  # DEC F-float: the two 16-bit halves swapped, and 4 times an IEEE float
        return struct.unpack("<f", raw[2:4] + raw[0:2])[0] / 4.0
    return struct.unpack("<f", raw)[0]


def read_c3d_header(path: str | Path) -> C3DHeader:
    """The header of a C3D file, read byte by byte (not through ezc3d).

    Raises
    ------
    InputError
        Naming the file: shorter than a header, no C3D key, an unknown processor type, a last
        frame before the first, analog values that are not whole samples per channel.
    """
    p = _existing(path)
    size = p.stat().st_size
    with p.open("rb") as fh:
        head = fh.read(_BLOCK)
        if len(head) < _BLOCK or head[1] != 0x50:
            raise InputError("not a C3D file (no 512-byte header with the C3D key 0x50)", file=p, field="header")
        fh.seek((max(head[0], 1) - 1) * _BLOCK)
        params = fh.read(4)
    if len(params) < 4 or params[3] not in _PROCESSORS:
        raise InputError("truncated or not a C3D file: no parameter section with a known processor type (84-86)",
                         file=p, field="header", value=size)
    processor = _PROCESSORS[params[3]]
    w = struct.unpack((">" if processor == "mips" else "<") + "12H", head[:24])
    header = C3DHeader(n_points=w[1], analog_per_frame=w[2], first_frame=w[3], last_frame=w[4],
                       scale=_float(head[12:16], processor), data_start_block=w[8], analog_samples_per_frame=w[9],
                       frame_rate_hz=_float(head[20:24], processor), processor=processor, file_size_bytes=size)
    if header.last_frame < header.first_frame:
        raise InputError(f"the header's last frame {header.last_frame} is before its first {header.first_frame}",
                         file=p, field="header")
    if header.analog_samples_per_frame and header.analog_per_frame % header.analog_samples_per_frame:
        raise InputError(f"the header's {header.analog_per_frame} analog values per frame are not whole samples of "
                         f"{header.analog_samples_per_frame} per channel", file=p, field="header")
    return header


def check_c3d(path: str | Path) -> C3DHeader:
    """The header of a C3D file, checked against the file's size (cheap: reads 512 bytes and a
    few more, so a problem file's check can run it before any data are read).

    Raises
    ------
    InputError
        As :func:`read_c3d_header`, or a file shorter than its header promises.
    """
    p = _existing(path)
    header = read_c3d_header(p)
    _check_size(p, header)
    return header


def _check_size(p: Path, h: C3DHeader) -> None:
    if h.last_frame >= _HEADER_MAX_FRAME or h.file_size_bytes >= h.expected_size_bytes:
        return
    held = max(0, h.file_size_bytes - (h.data_start_block - 1) * _BLOCK) // max(h.frame_bytes, 1)
    raise InputError(f"truncated: the header promises {h.n_frames} frames ({h.expected_size_bytes} bytes), the file "
                     f"has {h.file_size_bytes} bytes, {held} whole frames", file=p, field="header")


def _param(params: dict, group: str, name: str) -> np.ndarray | None:
    entry = params.get(group, {}).get(name)
    return None if entry is None else np.ravel(np.asarray(entry["value"]))


def _check_parameters(p: Path, h: C3DHeader, c: ezc3d.c3d, platforms: list) -> None:
    """The parameters against the header and each other (each mismatch names both values)."""
    params = c["parameters"]
    rate = _param(params, "POINT", "RATE")
    if h.n_points and rate is not None and rate.size and not np.isclose(float(rate[0]), h.frame_rate_hz, rtol=1e-3):
        raise InputError(f"POINT:RATE disagrees with the header's frame rate {h.frame_rate_hz:g} Hz", file=p,
                         field="POINT:RATE", value=float(rate[0]))
    if h.n_analog_channels:
        arate = _param(params, "ANALOG", "RATE")
        want = h.frame_rate_hz * h.analog_samples_per_frame
        if arate is None or not arate.size or not np.isclose(float(arate[0]), want, rtol=1e-3):
            raise InputError(f"ANALOG:RATE disagrees with the header ({h.analog_samples_per_frame} samples per frame at "
                             f"{h.frame_rate_hz:g} Hz = {want:g} Hz)", file=p, field="ANALOG:RATE",
                             value=None if arate is None or not arate.size else float(arate[0]))
        used = _param(params, "ANALOG", "USED")
        if used is not None and used.size and int(used[0]) != h.n_analog_channels:
            raise InputError(f"ANALOG:USED disagrees with the header's {h.n_analog_channels} analog channels", file=p,
                             field="ANALOG:USED", value=int(used[0]))
    n_analog = np.asarray(c["data"]["analogs"]).shape[-1] if h.n_analog_channels else 0
    n_points = np.asarray(c["data"]["points"]).shape[-1] if h.n_points else 0
    if h.last_frame < _HEADER_MAX_FRAME and ((h.n_points and n_points != h.n_frames)
                                              or (n_analog and n_analog != h.n_frames * h.analog_samples_per_frame)):
        raise InputError(f"the data hold {n_points or n_analog // max(h.analog_samples_per_frame, 1)} frames, the header "
                         f"promises {h.n_frames}", file=p, field="header")
    plates = _param(params, "FORCE_PLATFORM", "USED")
    n_plates = int(plates[0]) if plates is not None and plates.size else 0
    # Plates declared in a file without analog samples (a static trial) have no data to check:
    # read_c3d says "no force plate data" where forces are required.
    if n_plates and h.n_analog_channels:
        channels = _param(params, "FORCE_PLATFORM", "CHANNEL")
        if channels is None or channels.size < 6 * n_plates:
            raise InputError(f"FORCE_PLATFORM:USED says {n_plates} plates but FORCE_PLATFORM:CHANNEL lists "
                             f"{0 if channels is None else channels.size // 6}", file=p, field="FORCE_PLATFORM:CHANNEL")
        if channels.max() > h.n_analog_channels:
            raise InputError(f"FORCE_PLATFORM:CHANNEL names analog channel {int(channels.max())}, the file has "
                             f"{h.n_analog_channels}", file=p, field="FORCE_PLATFORM:CHANNEL")
        found = len(platforms)
        if found != n_plates:
            raise InputError(f"FORCE_PLATFORM:USED says {n_plates} plates, {found} could be read", file=p,
                             field="FORCE_PLATFORM:USED", value=n_plates)


_NUMPY_PLATE_TYPES = (2, 4)
"""Plate types whose wrench is computed here from the analog channels (six channels Fx, Fy, Fz,
Mx, My, Mz; type 4 through its 6 x 6 calibration matrix); other types go through ezc3d."""


def _raw(params: dict, group: str, name: str) -> np.ndarray | None:
    """A parameter's values in the file's order (ezc3d reshapes them column-major)."""
    entry = params.get(group, {}).get(name)
    return None if entry is None else np.ravel(np.asarray(entry["value"]), order="F")


def _platforms(c: ezc3d.c3d) -> list[dict] | None:
    """ezc3d's force-platform extraction (``ForcePlatform::extractData``) in NumPy, or ``None``
    when a plate is of another type or its parameters are incomplete (ezc3d then extracts, and
    names what is wrong).

    The same formulas as ezc3d: plate axes from the corners (x = c0 - c1, y = c0 - c3, z = x x y,
    y = z x x), the origin's sign made negative in z, moments moved to the plate centre
    (``M + F x origin``), COP ``(-My / Fz, Mx / Fz, 0)`` in the plate, ``Tz = M + F x COP``; then
    into the lab with the plate axes and the corners' mean. ezc3d's Python wrapper converts each
    sample of each plate to NumPy one at a time: 0.7 s for a seven-plate file of 4,350 samples,
    ten times the rest of the read.
    """
    params = c["parameters"]
    fp = params.get("FORCE_PLATFORM", {})
    used = _raw(params, "FORCE_PLATFORM", "USED")
    n_plates = int(used[0]) if used is not None and used.size else 0
    types, corners, origins = (_raw(params, "FORCE_PLATFORM", k) for k in ("TYPE", "CORNERS", "ORIGIN"))
    channels = fp.get("CHANNEL")
    if (not n_plates or types is None or corners is None or origins is None or channels is None
            or types.size < n_plates or corners.size < 12 * n_plates or origins.size < 3 * n_plates
            or any(int(t) not in _NUMPY_PLATE_TYPES for t in types[:n_plates])):
        return None
    chan = np.asarray(channels["value"])
    if chan.ndim == 1:
        chan = chan[:, None]
    if chan.shape[0] < 6 or chan.shape[1] < n_plates:
        return None
    analogs = np.asarray(c["data"]["analogs"], dtype=float)[0]  # (channels, samples)
    cal = fp.get("CAL_MATRIX")
    units = params.get("POINT", {}).get("UNITS", {}).get("value", [])
    unit_position = units[0] if len(units) else "m"
    funits = fp.get("UNITS", {}).get("value", [])
    unit_force = funits[0] if len(funits) else "N"
    out = []
    for i in range(n_plates):
        kind = int(types[i])
        corner = corners[12 * i: 12 * (i + 1)].reshape(4, 3).astype(float)
        origin = origins[3 * i: 3 * (i + 1)].astype(float)
        if origin[2] > 0.0:
            origin = -origin
        x, y = corner[0] - corner[1], corner[0] - corner[3]
        z = np.cross(x, y)
        y = np.cross(z, x)
        axes = np.column_stack([x / np.linalg.norm(x), y / np.linalg.norm(y), z / np.linalg.norm(z)])
        idx = chan[:6, i].astype(int) - 1
        if idx.min() < 0 or idx.max() >= len(analogs):
            return None
        raw = analogs[idx]  # (6, samples)
        if kind == 4:
            values = None if cal is None else np.ravel(np.asarray(cal["value"]), order="F")
            if values is None:
                return None
            if values.size == 0:
                matrix = np.eye(6)
            else:
                dims = np.shape(cal["value"])
                skip = int(dims[0]) * int(dims[1]) if len(dims) >= 2 else 36
                if len(dims) < 3 or dims[2] <= i:
                    return None
                matrix = values[skip * i: skip * i + 36].reshape(6, 6).T  # C(r, s) = val[s * 6 + r]
            raw = matrix @ raw
        with np.errstate(divide="ignore", invalid="ignore"):  # an unloaded plate's COP is inf or NaN, as ezc3d's
            force, moment = raw[:3], raw[3:] + np.cross(raw[:3], origin, axis=0)
            cop = np.array([-moment[1] / force[2], moment[0] / force[2], np.zeros(force.shape[1])])
            tz = moment - np.cross(force, -cop, axis=0)
            out.append({"unit_force": unit_force, "unit_moment": unit_force + unit_position,
                        "unit_position": unit_position, "force": axes @ force, "moment": axes @ moment,
                        "center_of_pressure": axes @ cop + corner.mean(axis=0)[:, None], "Tz": axes @ tz})
    return out


def read_c3d(
    path: str | Path,
    *,
    vertical: str = "auto",
    forward: str = "auto",
    require_forces: bool = True,
) -> Trial:
    """Read markers and force plates from a C3D file (ezc3d), in SI units and the lab convention.

    Parameters
    ----------
    path:
        The C3D file.
    vertical, forward:
        ``"auto"`` (see :mod:`.trial`) or a signed file axis (``"+z"``, ``"-x"``...).
    require_forces:
        Raise :class:`InputError` when the file has no force plate data (a static trial needs
        ``require_forces=False`` and a declared ``vertical``).

    Returns
    -------
    Trial
        Markers (``POINT:UNITS`` converted to m, ``POINT:RATE``) and force plates (ezc3d's
        ``force``, ``center_of_pressure`` converted from its ``unit_position``, ``Tz`` as the
        free moment), starting at the header's first frame.

    Raises
    ------
    InputError
        Missing or unreadable file; a file shorter than its header promises, or whose parameters
        disagree with its header (module docstring); no force plates, unknown units, NaN in a
        force channel.
    """
    p = _existing(path)
    header = check_c3d(p)
    try:
        c = ezc3d.c3d(str(p))
        platforms = _platforms(c) if header.n_analog_channels else []
        if platforms is None:  # a plate type or layout that ezc3d extracts (or rejects)
            c = ezc3d.c3d(str(p), extract_forceplat_data=True)
            platforms = c["data"].get("platform", [])
    except Exception as exc:  # ezc3d raises bare RuntimeError/OSError/ValueError on bad files
        raise InputError(f"cannot read as C3D ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})",
                         file=p) from exc
    _check_parameters(p, header, c, platforms)
    params = c["parameters"]
    markers = None
    pts = np.asarray(c["data"]["points"], dtype=float)
    rate = float(np.ravel(params["POINT"]["RATE"]["value"])[0]) if "RATE" in params["POINT"] else 0.0
    first = int(c["header"]["points"]["first_frame"])
    if pts.ndim == 3 and pts.shape[1] > 0 and pts.shape[2] > 0:
        units = params["POINT"].get("UNITS", {}).get("value", ["mm"])
        scale = _unit_scale(units[0] if len(units) else "mm", _LENGTH_TO_M, file=p, field="POINT:UNITS")
        labels = list(params["POINT"]["LABELS"]["value"])
        i = 2
        while f"LABELS{i}" in params["POINT"]:  # C3D stores more than 255 labels in LABELS2, ...
            labels += list(params["POINT"][f"LABELS{i}"]["value"])
            i += 1
        labels = [s.strip() for s in labels[: pts.shape[1]]]
        marker_pos = np.transpose(pts[:3], (2, 1, 0)) * scale
        rate = _rate(rate, file=p, field="POINT:RATE")
        markers = (labels, rate, marker_pos, first / rate)

    plates = [pf for pf in platforms if np.asarray(pf["force"]).shape[-1] > 0]
    if not plates:
        if require_forces:
            raise InputError("no force plate data (FORCE_PLATFORM group absent, unused or without analog samples)", file=p, field="FORCE_PLATFORM")
        forces = None
    else:
        arate = _rate(float(np.ravel(params["ANALOG"]["RATE"]["value"])[0]), file=p, field="ANALOG:RATE")
        afirst = int(c["header"]["analogs"]["first_frame"])
        f, cop, tz = [], [], []
        for i, pf in enumerate(plates):
            if str(pf["unit_force"]).strip().upper() != "N":
                raise InputError("force unit must be N", file=p, field=f"FORCE_PLATFORM {i + 1} unit_force", value=pf["unit_force"])
            cs = _unit_scale(pf["unit_position"], _LENGTH_TO_M, file=p, field=f"FORCE_PLATFORM {i + 1} unit_position")
            ms = _unit_scale(pf["unit_moment"], _MOMENT_TO_NM, file=p, field=f"FORCE_PLATFORM {i + 1} unit_moment")
            fi = np.asarray(pf["force"], dtype=float).T
            _check_finite(fi, file=p, field=f"FORCE_PLATFORM {i + 1} force", rate_hz=arate, start_s=afirst / arate)
            f.append(fi)
            cop.append(np.asarray(pf["center_of_pressure"], dtype=float).T * cs)
            tz.append(np.asarray(pf["Tz"], dtype=float).T * ms)
        forces = ([str(i + 1) for i in range(len(plates))], arate, np.stack(f, 1), np.stack(cop, 1), np.stack(tz, 1), afirst / arate)
    return _assemble(p, markers, forces, vertical=vertical, forward=forward)
