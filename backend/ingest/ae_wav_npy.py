"""Hand-made captures: WAV (soundfile) and NumPy ``.npy`` files.

WAV: one record per channel at the file's sample rate; float WAV samples are taken as volts,
PCM samples as fractions of full scale with full scale = 1 V (WAV carries no volts; metadata
says so). ``.npy``: a 1-D array is one record, a 2-D array ``(n_samples, n_channels)`` one
record per column; the sample rate must come with the upload. Pickled objects are refused.
"""

from __future__ import annotations

import pathlib
import struct

import numpy as np
import soundfile

from backend.ingest.ae_capture import AECapture, AERecord, finite_samples, make_record
from backend.ingest.errors import IngestError


def read(
    path: pathlib.Path, *, kind: str = "wav", sample_rate_hz: float | None = None
) -> AECapture:
    """Read a ``.wav`` (``kind="wav"``) or ``.npy`` (``kind="npy"``) capture.

    Raises
    ------
    IngestError
        422 for unreadable content, an object array, or a ``.npy`` without sample rate.
    """
    return _read_npy(path, sample_rate_hz) if kind == "npy" else _read_wav(path)


# chosen: real WAV files carry a handful of chunks (fmt, fact, LIST, bext, ...) before the
# data; walking millions of empty 8-byte chunks would only cost time.
MAX_WAV_CHUNKS = 1000
UNKNOWN_LENGTH = 0xFFFF_FFFF  # what a writer to a pipe leaves when it cannot seek back


def check_wav_data_size(path: pathlib.Path) -> None:
    """Refuse a RIFF/RF64 WAV whose ``data`` chunk declares more bytes than the file holds.

    libsndfile reads such a file without complaint (the frames that are there), so a
    truncated capture would pass as a shorter one. Other layouts are left to libsndfile.

    Raises
    ------
    IngestError
        422 naming the declared and the present size.
    """
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(12)
        if len(head) < 12 or head[:4] not in (b"RIFF", b"RF64") or head[8:] != b"WAVE":
            return
        pos, ds64_data = 12, None
        for _ in range(MAX_WAV_CHUNKS):
            f.seek(pos)
            header = f.read(8)
            if len(header) < 8:
                return  # no data chunk: libsndfile says so
            chunk_id, chunk_size = struct.unpack("<4sI", header)
            if chunk_id == b"ds64" and chunk_size >= 16:  # RF64: the 64-bit sizes
                _, ds64_data = struct.unpack("<QQ", f.read(16))
            if chunk_id == b"data":
                declared = chunk_size
                if head[:4] == b"RF64" and chunk_size == UNKNOWN_LENGTH and ds64_data is not None:
                    declared = ds64_data
                holds = size - pos - 8
                if declared > holds:
                    hint = (
                        " (the placeholder of a writer that could not seek back: rewrite the "
                        "file with its real length)"
                        if declared == UNKNOWN_LENGTH
                        else " (truncated?)"
                    )
                    raise IngestError(
                        f"WAV data chunk declares {declared} bytes but the file holds {holds}"
                        + hint
                    )
                return
            pos += 8 + chunk_size + (chunk_size & 1)  # chunks are padded to even sizes
    raise IngestError(f"WAV file with more than {MAX_WAV_CHUNKS} chunks before its data")


def _read_wav(path: pathlib.Path) -> AECapture:
    check_wav_data_size(path)
    try:
        info = soundfile.info(str(path))
        data, fs = soundfile.read(str(path), dtype="float64", always_2d=True)
    except (RuntimeError, soundfile.LibsndfileError, ValueError) as e:
        raise IngestError(f"unreadable WAV file: {e}"[:300]) from e
    records = tuple(
        make_record(
            f"WAV channel {k + 1}",
            samples=finite_samples(data[:, k], f"WAV channel {k + 1}"),
            sample_rate_hz=float(fs),
            channel=f"{k + 1}",
        )
        for k in range(data.shape[1])
    )
    meta = {"subtype": info.subtype, "volts_per_full_scale": 1.0, "channels": info.channels}
    return AECapture(kind="wav", records=records, metadata=meta)


def _float32_data_offset(path: pathlib.Path) -> int | None:
    """Where a 1-D little-endian float32 C-order ``.npy``'s samples start (a multiple of 4:
    the format pads its header to 64 bytes), else ``None``."""
    with path.open("rb") as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            return None
        offset = f.tell()
    if dtype != np.dtype("<f4") or fortran or len(shape) != 1 or offset % 4:
        return None
    return offset


def _read_npy(path: pathlib.Path, sample_rate_hz: float | None) -> AECapture:
    try:
        data = np.load(path, allow_pickle=False, mmap_mode=None)
    except ValueError as e:
        raise IngestError(f"unreadable .npy file (object arrays are refused): {e}"[:300]) from e
    if not isinstance(data, np.ndarray) or data.ndim not in (1, 2):
        raise IngestError(f".npy must hold a 1-D or 2-D array, got {getattr(data, 'shape', '?')}")
    if sample_rate_hz is None:
        raise IngestError(".npy files carry no sample rate: give sample_rate_hz with the upload")
    columns = [data] if data.ndim == 1 else [data[:, k] for k in range(data.shape[1])]
    in_place = _float32_data_offset(path) if data.ndim == 1 else None
    records: list[AERecord] = []
    for k, col in enumerate(columns):
        what = f".npy column {k + 1}"
        records.append(
            make_record(
                what,
                samples=finite_samples(col, what),
                sample_rate_hz=float(sample_rate_hz),
                channel=f"{k + 1}",
                source_byte_offset=in_place,
            )
        )
    meta = {"dtype": str(data.dtype), "shape": list(data.shape)}
    return AECapture(kind="npy", records=tuple(records), metadata=meta)
