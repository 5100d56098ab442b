"""Ingest under load: N concurrent uploaders of large files plus dashboard readers.

Run: ``.venv/bin/python benchmarks/ingest_load.py [--uploaders 20] [--duration-s 60]
[--min-mb 5] [--max-mb 50] [--readers 2]``

Starts ``axiswatch serve`` on loopback in a child process (a fresh data dir), writes a pool
of valid ``.npy`` AE captures between ``--min-mb`` and ``--max-mb`` (one of them 10 MB),
then for ``--duration-s``:

- each uploader streams a pool file (made unique per upload by patching two samples, so
  the server cannot answer "seen before") as multipart with an exact ``Content-Length``
  and an ``Idempotency-Key``, hashing what it sends; a 503 is retried after its
  ``Retry-After`` and counted as ``busy``; anything else non-2xx, or no answer, is an error;
- each reader does ``GET /api/v1/uploads`` and ``GET /api/v1/machines`` in a loop;
- the server's RSS (main process) is sampled every 2 s.

Afterwards the server is stopped and every acknowledged upload is looked up in the SQLite
file (read-only): present, and its stored content (blob file or ``upload_chunks``) re-hashes
to the SHA-256 the uploader computed — else ``lost``.

Prints ``RESULT uploads_per_s=<x> p99_upload_s=<s> p99_read_ms=<ms> errors=<n> lost=<n>``
and a ``DETAIL`` line (p50s, the 10 MB p99, MB/s, busy answers, RSS first/max/last).
Targets (issue 8) with 20 uploaders: 0 errors, 0 lost, p99 of a 10 MB upload <= 2 s,
reads p99 <= 300 ms, worker RSS flat.
"""

from __future__ import annotations

import argparse
import hashlib
import secrets
import sqlite3
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from backend.agent.client import read_token
from tests.backend.agent_support import make_token_file
from tests.backend.stored import stored_content
from tests.conftest import Server, start_server

MiB = 1024 * 1024
CHUNK = 256 * 1024


@dataclass
class PoolFile:
    path: Path
    size: int
    data_offset: int  # where the float32 samples start (after the .npy header)


@dataclass
class Stats:
    uploads: list[tuple[float, int]] = field(default_factory=list)  # (seconds, bytes)
    # 10 MB uploads: (seconds until the last body byte left, seconds from then to the answer)
    phases_10mb: list[tuple[float, float]] = field(default_factory=list)
    acked: list[tuple[int, str, int]] = field(default_factory=list)  # (id, sha256, bytes)
    reads_ms: list[float] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    busy: int = 0
    rss_mb: list[tuple[float, float]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)


def write_pool(folder: Path, sizes_mb: list[float]) -> list[PoolFile]:
    """Valid .npy float32 captures of the given sizes, written in pieces."""
    pool = []
    rng = np.random.default_rng(0)
    for i, mb in enumerate(sizes_mb):
        n = int(mb * MiB) // 4
        path = folder / f"pool_{i}_{mb:.0f}MB.npy"
        with path.open("wb") as f:
            np.lib.format.write_array_header_1_0(
                f, {"descr": "<f4", "fortran_order": False, "shape": (n,)}
            )
            offset = f.tell()
            left = n
            while left:
                k = min(left, 1 << 20)
                f.write(rng.normal(0, 0.004, k).astype("<f4").tobytes())
                left -= k
        pool.append(PoolFile(path, path.stat().st_size, offset))
    return pool


def body(
    pool_file: PoolFile,
    unique: bytes,
    fields: dict[str, str],
    digest: hashlib._Hash,
    sent: list[float] | None = None,
) -> tuple[Iterator[bytes], int, str]:
    """A streamed multipart body of ``pool_file`` with ``unique`` patched in after the
    header; hashes the file bytes into ``digest`` as they go out."""
    boundary = "bench-" + secrets.token_hex(12)
    head = b"".join(
        f'--{boundary}\r\nContent-Disposition: form-data; name="{k}"\r\n\r\n{v}\r\n'.encode()
        for k, v in fields.items()
    )
    head += (
        f'--{boundary}\r\nContent-Disposition: form-data; name="file"; '
        f'filename="{pool_file.path.name}"\r\nContent-Type: application/octet-stream\r\n\r\n'
    ).encode()
    tail = f"\r\n--{boundary}--\r\n".encode()

    def chunks() -> Iterator[bytes]:
        yield head
        with pool_file.path.open("rb") as f:
            first = f.read(pool_file.data_offset + len(unique))
            first = first[: pool_file.data_offset] + unique
            digest.update(first)
            yield first
            while chunk := f.read(CHUNK):
                digest.update(chunk)
                yield chunk
        yield tail
        if sent is not None:
            sent.append(time.monotonic())

    length = len(head) + pool_file.size + len(tail)
    return chunks(), length, f"multipart/form-data; boundary={boundary}"


def uploader(
    n: int, url: str, token: str, pool: list[PoolFile], deadline: float, stats: Stats
) -> None:
    rng = np.random.default_rng(1000 + n)
    count = 0
    with httpx.Client(timeout=httpx.Timeout(120, connect=10)) as client:
        while time.monotonic() < deadline:
            count += 1
            pool_file = pool[int(rng.integers(len(pool)))]
            unique = np.array([n, count], dtype="<f4").tobytes()
            key = f"bench-{n}-{count}-{secrets.token_hex(4)}"
            fields = {"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "10000000"}
            t0 = time.monotonic()
            while True:
                digest = hashlib.sha256()
                sent: list[float] = []
                content, length, ctype = body(pool_file, unique, fields, digest, sent)
                headers = {
                    "Content-Type": ctype,
                    "Content-Length": str(length),
                    "Idempotency-Key": key,
                    "Authorization": f"Bearer {token}",
                }
                try:
                    r = client.post(url + "/api/v1/uploads", content=content, headers=headers)
                except httpx.HTTPError as exc:
                    with stats.lock:
                        stats.errors.append(f"uploader {n}: {type(exc).__name__} {exc}")
                    break
                if r.status_code == 503:
                    with stats.lock:
                        stats.busy += 1
                    time.sleep(float(r.headers.get("retry-after", "1")))
                    continue
                answered = time.monotonic()
                elapsed = answered - t0
                if r.status_code in (200, 201) and r.json().get("sha256") == digest.hexdigest():
                    with stats.lock:
                        stats.uploads.append((elapsed, pool_file.size))
                        if abs(pool_file.size / MiB - 10) < 0.5 and sent:
                            stats.phases_10mb.append((sent[0] - t0, answered - sent[0]))
                        stats.acked.append(
                            (int(r.json()["id"]), digest.hexdigest(), pool_file.size)
                        )
                else:
                    with stats.lock:
                        stats.errors.append(f"uploader {n}: {r.status_code} {r.text[:200]}")
                break


def reader(url: str, token: str, deadline: float, stats: Stats) -> None:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    with httpx.Client(timeout=30, headers=headers) as client:
        while time.monotonic() < deadline:
            for path in ("/api/v1/uploads?limit=50", "/api/v1/machines"):
                t0 = time.monotonic()
                try:
                    r = client.get(url + path)
                    ok = r.status_code == 200
                    why = f"{r.status_code} {r.text[:200]}"
                except httpx.HTTPError as exc:
                    ok, why = False, f"{type(exc).__name__} {exc}"
                with stats.lock:
                    if ok:
                        stats.reads_ms.append(1e3 * (time.monotonic() - t0))
                    else:
                        stats.errors.append(f"reader {path}: {why}")
            time.sleep(0.25)  # a dashboard refreshing, not a flood


def rss_sampler(pid: int, stop: threading.Event, stats: Stats) -> None:
    t0 = time.monotonic()
    while not stop.is_set():
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    stats.rss_mb.append((time.monotonic() - t0, int(line.split()[1]) / 1024))
        except OSError:
            return
        stop.wait(2.0)


def lost_uploads(server: Server, acked: list[tuple[int, str, int]]) -> list[str]:
    con = sqlite3.connect(f"file:{server.db_path}?mode=ro", uri=True)
    try:
        lost = []
        for upload_id, sha, size in acked:
            row = con.execute("SELECT sha256 FROM uploads WHERE id = ?", (upload_id,)).fetchone()
            data = stored_content(con, upload_id) if row else b""
            if row is None or row[0] != sha or hashlib.sha256(data).hexdigest() != sha:
                lost.append(f"upload {upload_id}: {row}, {len(data)} of {size} bytes")
        return lost
    finally:
        con.close()


def server_error_lines(log: str) -> list[tuple[str, int]]:
    """The distinct exception lines of the server log, most frequent first."""
    counts: dict[str, int] = {}
    for line in log.splitlines():
        text = line.strip()
        if text and (text.split(":")[0].endswith(("Error", "Exception")) or " ERROR " in text):
            text = text[:240]
            counts[text] = counts.get(text, 0) + 1
    return sorted(counts.items(), key=lambda kv: -kv[1])


def p(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    if len(values) == 1:
        return values[0]
    return statistics.quantiles(values, n=100, method="inclusive")[int(q) - 1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--uploaders", type=int, default=20)
    ap.add_argument("--readers", type=int, default=2)
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--min-mb", type=float, default=5.0)
    ap.add_argument("--max-mb", type=float, default=50.0)
    ap.add_argument("--pool", type=int, default=6, help="distinct file sizes in the pool")
    ap.add_argument("--data-dir", type=Path, default=None, help="keep the server data here")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory(prefix="axiswatch-load-") as tmp_name:
        tmp = Path(tmp_name)
        sizes = list(np.linspace(args.min_mb, args.max_mb, max(args.pool - 1, 1)))
        if args.min_mb <= 10 <= args.max_mb:
            sizes.append(10.0)
        pool_dir = tmp / "pool"
        pool_dir.mkdir()
        pool = write_pool(pool_dir, sorted(set(sizes)))
        print(
            f"pool: {', '.join(f'{f.size / MiB:.1f}' for f in pool)} MiB; "
            f"{args.uploaders} uploaders, {args.readers} readers, {args.duration_s:.0f} s",
            flush=True,
        )
        server = start_server(args.data_dir or tmp / "data")
        stats = Stats()
        try:
            token = read_token(make_token_file(server.data_dir, tmp / "token"))
            read_token_ = token
            try:
                read_token_ = read_token(
                    make_token_file(server.data_dir, tmp / "viewer", machine=None, role="viewer")
                )
            except Exception as exc:  # no viewer tokens on this server: readers reuse it
                print(f"(no viewer token: {exc}; readers use the uploader token)")
            stop = threading.Event()
            sampler = threading.Thread(
                target=rss_sampler, args=(server.process.pid, stop, stats), daemon=True
            )
            sampler.start()
            t_start = time.monotonic()
            deadline = t_start + args.duration_s
            threads = [
                threading.Thread(
                    target=uploader, args=(i, server.url, token, pool, deadline, stats)
                )
                for i in range(args.uploaders)
            ]
            threads += [
                threading.Thread(target=reader, args=(server.url, read_token_, deadline, stats))
                for _ in range(args.readers)
            ]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            wall = time.monotonic() - t_start
            stop.set()
        finally:
            server.stop()
        lost = lost_uploads(server, stats.acked)
        server_errors = server_error_lines(server.log())

    times = [s for s, _ in stats.uploads]
    ten = [s for s, b in stats.uploads if abs(b / MiB - 10) < 0.5]
    mbytes = sum(b for _, b in stats.uploads) / MiB
    rss = [m for _, m in stats.rss_mb]
    rss_series = " ".join(f"{t:.0f}s:{m:.0f}" for t, m in stats.rss_mb[:: max(len(rss) // 15, 1)])
    print(f"RSS_MB {rss_series}")
    for e in stats.errors[:10]:
        print("ERROR", e)
    for line, count in server_errors[:10]:
        print(f"SERVER_ERROR x{count}: {line}")
    if stats.phases_10mb:
        send, answer = zip(*stats.phases_10mb, strict=True)
        print(
            f"PHASES_10MB send p50={p(list(send), 50):.2f} p99={p(list(send), 99):.2f} s, "
            f"after the body p50={p(list(answer), 50):.2f} p99={p(list(answer), 99):.2f} s"
        )
    print(
        f"DETAIL uploads={len(times)} MB_per_s={mbytes / wall:.1f} "
        f"p50_upload_s={p(times, 50):.2f} p99_10MB_upload_s={p(ten, 99):.2f} (n={len(ten)}) "
        f"p50_read_ms={p(stats.reads_ms, 50):.0f} "
        f"reads={len(stats.reads_ms)} busy_503={stats.busy} "
        f"rss_mb_first={rss[0] if rss else float('nan'):.0f} "
        f"rss_mb_max={max(rss) if rss else float('nan'):.0f} "
        f"rss_mb_last={rss[-1] if rss else float('nan'):.0f}"
    )
    print(
        f"RESULT uploads_per_s={len(times) / wall:.2f} p99_upload_s={p(times, 99):.2f} "
        f"p99_read_ms={p(stats.reads_ms, 99):.0f} errors={len(stats.errors)} lost={len(lost)}"
    )
    return 0 if not stats.errors and not lost else 1


if __name__ == "__main__":
    raise SystemExit(main())
