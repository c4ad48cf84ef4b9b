"""A pool of lakes from many sites on object storage (S3 or any S3-compatible store).

Layout in the bucket: each site's lake under its own Hive partition::

    s3://<bucket>/<prefix>/site=<site>/<stream>/session=<id>/part-….parquet

so one ``read_parquet('…/site=*/<stream>/session=*/*.parquet',
hive_partitioning = true)`` gives every site's sessions with ``site`` and
``session`` as columns. :func:`push` uploads a local lake (pyarrow's S3
filesystem, already a dependency); :func:`connect` opens DuckDB over the pool,
through DuckDB's httpfs extension when the optional extra ``teleassist[s3]``
is installed, else through pyarrow's S3 file system with any DuckDB (the
httpfs wheel pins duckdb 1.5.5, which runs the analysis metrics query far
slower than 2.x: ``benchmarks/notes.md``).

Why a push tool rather than ``aws s3 sync``: it uploads only finished parts
(never the logger's ``_wal/``, ``_quarantine/`` or a hidden temporary file),
checks that each Parquet footer reads before a file enters the pool, and
mirrors each session partition it pushes, so parts that compaction merged
locally are removed remotely instead of being counted twice. Sessions that
exist only in the pool (pruned locally to free disk) are left alone. Files
are immutable once written, so "same name and size" means "already there".

Credentials come from the standard environment variables
(``AWS_ACCESS_KEY_ID``, ``AWS_SECRET_ACCESS_KEY``, ``AWS_SESSION_TOKEN``,
``AWS_REGION``, ``AWS_ENDPOINT_URL``), never from flags.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal
from urllib.parse import urlparse

from teleassist.errors import TeleassistError, UsageError
from teleassist.lake import layout
from teleassist.schemas import Stream, keys

if TYPE_CHECKING:
    import duckdb
    import pyarrow.fs

_BUCKET = re.compile(r"^[a-z0-9][a-z0-9.\-]{1,61}[a-z0-9]$")
_PREFIX = re.compile(r"^[A-Za-z0-9_.\-=/]*$")


class PoolError(TeleassistError):
    """The object store refused, or the pool is not readable."""


@dataclass(frozen=True)
class PoolUrl:
    bucket: str
    prefix: str
    """Without leading or trailing slash; may be empty."""

    @classmethod
    def parse(cls, url: str) -> PoolUrl:
        u = urlparse(url)
        prefix = u.path.strip("/")
        if u.scheme != "s3" or not _BUCKET.match(u.netloc) or not _PREFIX.match(prefix) or ".." in prefix.split("/"):
            raise UsageError(f"{url!r} is not a pool URL: use s3://BUCKET[/PREFIX] (bucket: lowercase letters, digits, '.', '-')")
        return cls(u.netloc, prefix)

    def path(self, *parts: str) -> str:
        """The key (``bucket/prefix/…``) in pyarrow's notation."""
        return "/".join(p for p in (self.bucket, self.prefix, *parts) if p)

    def url(self, *parts: str) -> str:
        return "s3://" + self.path(*parts)


@dataclass(frozen=True)
class S3Settings:
    access_key: str = ""
    secret_key: str = ""
    session_token: str = ""
    region: str = "us-east-1"
    endpoint_url: str = ""
    """Empty: AWS itself; else e.g. http://127.0.0.1:9000 for MinIO, Ceph or a test server."""

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None, *, endpoint_url: str | None = None) -> S3Settings:
        env = os.environ if environ is None else environ
        return cls(
            access_key=env.get("AWS_ACCESS_KEY_ID", ""),
            secret_key=env.get("AWS_SECRET_ACCESS_KEY", ""),
            session_token=env.get("AWS_SESSION_TOKEN", ""),
            region=env.get("AWS_REGION") or env.get("AWS_DEFAULT_REGION") or "us-east-1",
            endpoint_url=endpoint_url if endpoint_url is not None else env.get("AWS_ENDPOINT_URL_S3") or env.get("AWS_ENDPOINT_URL", ""),
        )

    @property
    def endpoint(self) -> tuple[str, str]:
        """(host[:port], scheme) of a custom endpoint; ('', 'https') for AWS."""
        if not self.endpoint_url:
            return "", "https"
        u = urlparse(self.endpoint_url if "://" in self.endpoint_url else f"https://{self.endpoint_url}")
        return u.netloc, u.scheme or "https"


def filesystem(settings: S3Settings) -> pyarrow.fs.S3FileSystem:
    from pyarrow import fs

    host, scheme = settings.endpoint
    return fs.S3FileSystem(
        access_key=settings.access_key or None,
        secret_key=settings.secret_key or None,
        session_token=settings.session_token or None,
        region=settings.region,
        endpoint_override=host or None,
        scheme=scheme,
        allow_bucket_creation=False,
    )


@dataclass
class PushReport:
    uploaded: list[str] = field(default_factory=list)
    already_there: int = 0
    removed: list[str] = field(default_factory=list)
    """Remote parts of a pushed session that no longer exist locally (merged by compaction)."""
    unreadable: list[Path] = field(default_factory=list)
    bytes_uploaded: int = 0


def push(lake: Path, url: str, *, site: str, settings: S3Settings, dry_run: bool = False) -> PushReport:
    """Upload every finished, readable part of ``lake`` to the pool under ``site=<site>``."""
    import pyarrow.parquet as pq
    from pyarrow import fs

    keys.check_segment(site, "site")
    if not Path(lake).is_dir():
        raise UsageError(f"lake folder {lake} does not exist")
    pool = PoolUrl.parse(url)
    s3 = filesystem(settings)
    local = fs.LocalFileSystem()
    site_dir = f"site={site}"
    try:
        remote = {
            i.path: i.size
            for i in s3.get_file_info(fs.FileSelector(pool.path(site_dir), recursive=True, allow_not_found=True))
            if i.type == fs.FileType.File
        }
    except OSError as exc:
        raise PoolError(f"cannot list {pool.url(site_dir)}: {exc}") from None
    report = PushReport()
    pushed_partitions: dict[str, set[str]] = {}
    for part in layout.parts(lake):
        rel = part.relative_to(lake)
        key = pool.path(site_dir, *rel.parts)
        pushed_partitions.setdefault(pool.path(site_dir, *rel.parts[:-1]), set()).add(key)
        size = part.stat().st_size
        if remote.get(key) == size:
            report.already_there += 1
            continue
        try:
            pq.read_metadata(part)
        except Exception:  # a truncated or foreign file never enters the pool
            report.unreadable.append(part)  # kept in the partition's set: a good remote copy stays
            continue
        report.uploaded.append(pool.url(site_dir, *rel.parts))
        report.bytes_uploaded += size
        if not dry_run:
            try:
                fs.copy_files(str(part), key, source_filesystem=local, destination_filesystem=s3)
            except OSError as exc:
                raise PoolError(f"upload of {part} to {pool.url(site_dir, *rel.parts)} failed: {exc}") from None
    for partition, keep in pushed_partitions.items():
        for key in sorted(k for k in remote if k.rsplit("/", 1)[0] == partition and k not in keep and layout.is_part(Path(k))):
            report.removed.append("s3://" + key)
            if not dry_run:
                s3.delete_file(key)
    return report


# --- reading the pool -----------------------------------------------------------------------------
def _load_httpfs(con: duckdb.DuckDBPyConnection) -> None:
    import duckdb

    try:
        import duckdb_extension_httpfs  # the extension binary as a PyPI package (teleassist[s3])
    except ImportError:
        try:
            con.load_extension("httpfs")  # installed some other way (INSTALL httpfs, a bundled build)
            return
        except duckdb.Error:
            raise PoolError("reading a pool needs DuckDB's httpfs extension: pip install 'teleassist[s3]'") from None
    folder = Path(duckdb_extension_httpfs.__file__).parent / "extensions"
    wanted = folder / f"v{duckdb.__version__}" / "httpfs.duckdb_extension"
    if not wanted.exists():
        found = ", ".join(sorted(p.name for p in folder.iterdir())) if folder.is_dir() else "none"
        raise PoolError(
            f"duckdb-extension-httpfs has no build for DuckDB {duckdb.__version__} (it has {found}); pip install 'teleassist[s3]' pins a matching DuckDB"
        )
    con.load_extension(str(wanted))


Reader = Literal["auto", "httpfs", "arrow"]


def connect(url: str, settings: S3Settings, *, reader: Reader = "auto") -> duckdb.DuckDBPyConnection:
    """DuckDB over the pool: one view per stream present (``measured``, ``decision``, …) with ``site`` and ``session`` columns.

    ``httpfs``: DuckDB reads S3 itself (its httpfs extension, ``teleassist[s3]``,
    which pins the DuckDB it was built for). ``arrow``: pyarrow's S3 file
    system lists and reads the files and DuckDB scans them as Arrow datasets,
    with any DuckDB. ``auto``: httpfs when installed, else arrow.
    """
    import duckdb

    pool = PoolUrl.parse(url)
    con = duckdb.connect()
    if reader == "arrow" or (reader == "auto" and not _httpfs_installed()):
        _arrow_views(con, pool, settings)
        return con
    _load_httpfs(con)
    host, scheme = settings.endpoint
    con.execute(
        "CREATE SECRET teleassist_pool (TYPE s3, KEY_ID ?, SECRET ?, SESSION_TOKEN ?, REGION ?, ENDPOINT ?, URL_STYLE ?, USE_SSL ?, SCOPE ?)",
        [
            settings.access_key,
            settings.secret_key,
            settings.session_token,
            settings.region,
            host or "s3.amazonaws.com",
            "path" if host else "vhost",
            scheme == "https",
            pool.url(),
        ],
    )
    for stream in Stream:
        pattern = pool.url("site=*", stream.value, "session=*", "*.parquet")
        try:
            (n,) = con.execute("SELECT count(*) FROM glob(?)", [pattern]).fetchone()  # type: ignore[misc]
        except duckdb.Error as exc:
            raise PoolError(f"cannot list {pool.url()}: {exc}") from None
        if n:
            con.read_parquet(pattern, hive_partitioning=True, union_by_name=True).create_view(stream.value)
    return con


def _httpfs_installed() -> bool:
    from importlib.util import find_spec

    return find_spec("duckdb_extension_httpfs") is not None


def _arrow_views(con: duckdb.DuckDBPyConnection, pool: PoolUrl, settings: S3Settings) -> None:
    """One Arrow dataset per stream (schemas unified by name, as ``union_by_name``), registered with DuckDB."""
    import pyarrow as pa
    import pyarrow.dataset as ds
    import pyarrow.parquet as pq
    from pyarrow import fs

    s3 = filesystem(settings)
    try:
        files = [
            i.path
            for i in s3.get_file_info(fs.FileSelector(pool.path(), recursive=True, allow_not_found=True))
            if i.type == fs.FileType.File
        ]
    except OSError as exc:
        raise PoolError(f"cannot list {pool.url()}: {exc}") from None
    base = len(pool.path()) + 1
    for stream in Stream:
        paths = [f for f in files if layout.is_part(Path(f)) and _stream_of(f[base:]) == stream.value]
        if not paths:
            continue
        hive = pa.schema([("site", pa.string()), ("session", pa.string())])
        schema = pa.unify_schemas([*(pq.read_schema(p, filesystem=s3) for p in paths), hive])
        partitioning = ds.partitioning(hive, flavor="hive")
        dataset = ds.dataset(
            paths, schema=schema, filesystem=s3, format="parquet", partitioning=partitioning, partition_base_dir=pool.path()
        )
        con.register(stream.value, dataset)


def _stream_of(relative: str) -> str:
    """The stream folder of ``site=<site>/<stream>/session=<id>/part-….parquet``."""
    parts = relative.split("/")
    return parts[1] if len(parts) == 4 and parts[0].startswith("site=") and parts[2].startswith("session=") else ""


def streams(con: duckdb.DuckDBPyConnection) -> list[str]:
    """The stream views :func:`connect` created."""
    names = {r[0] for r in con.execute("SHOW TABLES").fetchall()}
    return [s.value for s in Stream if s.value in names]
