"""Pooling lakes from two sites in a bucket of an S3-compatible server on loopback, read back by DuckDB over httpfs.

Needs moto's S3 server (test extra). Both readers of the pool are run: pyarrow's
S3 file system (any DuckDB) and DuckDB's httpfs extension (the optional extra
``s3``, which pins duckdb 1.5.5; ``.ci/run`` runs these tests again in a
venv with it). A missing piece skips with the command that installs it.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from ports import free_port

from teleassist.bus import wait_until
from teleassist.cli import main
from teleassist.lake import arrow, layout
from teleassist.lake.pool import PoolUrl, S3Settings, connect, filesystem, push
from teleassist.schemas import MeasuredAction, Stream, TrialEvent, keys

pytest.importorskip("moto.server", reason="the S3 pool tests need an S3-compatible test server: pip install -e '.[test]' (moto[server])")
BUCKET = "teleassist-pool"


@pytest.fixture(scope="module")
def s3() -> Iterator[S3Settings]:
    """moto's S3 server in its own process on a free loopback port (in-process, DuckDB's reads would hold the GIL it needs)."""
    from pyarrow import fs

    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    settings = S3Settings(access_key="testing", secret_key="testing", region="us-east-1", endpoint_url=f"http://127.0.0.1:{port}")
    host, scheme = settings.endpoint
    admin = fs.S3FileSystem(
        access_key="testing", secret_key="testing", region="us-east-1", endpoint_override=host, scheme=scheme, allow_bucket_creation=True
    )

    def up() -> bool:
        try:
            admin.create_dir(BUCKET)
            return True
        except OSError:
            return False

    try:
        assert wait_until(up, 30.0, 0.1), "moto's S3 server did not start"
        yield settings
    finally:
        server.terminate()
        server.wait(10)


@pytest.fixture(params=["arrow", "httpfs"])
def reader(request: pytest.FixtureRequest) -> str:
    """Both ways DuckDB reads the pool: pyarrow's S3 file system (any DuckDB), and DuckDB's httpfs extension."""
    if request.param == "httpfs":
        pytest.importorskip(
            "duckdb_extension_httpfs",
            reason="the httpfs reader needs DuckDB's httpfs extension: pip install -e '.[s3]' (CI runs it in .venv-s3)",
        )
    return str(request.param)


def write_part(lake: Path, stream: Stream, session: str, msgs: list, n: int) -> Path:  # type: ignore[type-arg]
    rows = []
    for i, msg in enumerate(msgs):
        msg.session, msg.source, msg.seq = session, "test", i
        rows.append((keys.key(session, stream, "snp"), time.time_ns(), msg))
    table = arrow.to_table(stream, rows)
    path = layout.partition_dir(lake, stream, session) / layout.part_name(1_000 + n, "logger", n)
    return layout.write_atomic(path, lambda tmp: pq.write_table(table, tmp))


def make_lake(root: Path, session: str, participant: str) -> Path:
    lake = root / session
    write_part(lake, Stream.MEASURED, session, [MeasuredAction(interface="snp", action="Soft Puff", event_id=i) for i in range(5)], 0)
    write_part(lake, Stream.MEASURED, session, [MeasuredAction(interface="snp", action="Hard Sip", event_id=i) for i in range(3)], 1)
    write_part(lake, Stream.TRIAL, session, [TrialEvent(kind="start", trial_id="t1", participant=participant)], 0)
    # what must never reach the pool: the write-ahead log, a hidden temporary file
    (lake / layout.WAL_DIR).mkdir()
    (lake / layout.WAL_DIR / "logger.arrows").write_bytes(b"not yet data")
    (layout.partition_dir(lake, Stream.MEASURED, session) / ".part-x.parquet.tmp").write_bytes(b"half")
    return lake


def remote_keys(settings: S3Settings, prefix: str) -> list[str]:
    from pyarrow import fs

    return sorted(
        i.path
        for i in filesystem(settings).get_file_info(fs.FileSelector(f"{BUCKET}/{prefix}", recursive=True))
        if i.type == fs.FileType.File
    )


def test_pool_url_is_validated() -> None:
    assert PoolUrl.parse("s3://teleassist-pool/studies/2026").path("site=a") == "teleassist-pool/studies/2026/site=a"
    for bad in ("http://x/y", "s3://Bad_Bucket/x", "s3://ok-bucket/../escape", "s3://ok-bucket/it's"):
        with pytest.raises(Exception, match="not a pool URL"):
            PoolUrl.parse(bad)


def test_two_sites_pool_and_query_together(tmp_path: Path, s3: S3Settings, reader: str) -> None:
    url = f"s3://{BUCKET}/two-sites-{reader}"
    a = push(make_lake(tmp_path, "s-north-1", "P01"), url, site="north", settings=s3)
    b = push(make_lake(tmp_path, "s-south-1", "P07"), url, site="south", settings=s3)
    assert len(a.uploaded) == len(b.uploaded) == 3 and not a.unreadable
    objects = remote_keys(s3, f"two-sites-{reader}")
    assert all(layout.is_part(Path(k)) for k in objects), objects  # no WAL, no temporary file
    assert objects[0].startswith(f"{BUCKET}/two-sites-{reader}/site=north/measured/session=s-north-1/part-")
    con = connect(url, s3, reader=reader)  # type: ignore[arg-type]
    rows = con.sql("SELECT site, session, count(*), count(DISTINCT action) FROM measured GROUP BY ALL ORDER BY ALL").fetchall()
    assert rows == [("north", "s-north-1", 8, 2), ("south", "s-south-1", 8, 2)]
    assert con.sql("SELECT site, participant FROM trial ORDER BY site").fetchall() == [("north", "P01"), ("south", "P07")]


def test_push_is_idempotent_and_follows_compaction(tmp_path: Path, s3: S3Settings, reader: str) -> None:
    url = f"s3://{BUCKET}/compaction-{reader}"
    lake = make_lake(tmp_path, "s-east-1", "P02")
    push(lake, url, site="east", settings=s3)
    again = push(lake, url, site="east", settings=s3)
    assert again.uploaded == [] and again.already_there == 3 and again.removed == []
    # compaction merges the two measured parts into one; the pool must not count them twice
    old = sorted(layout.parts(lake, Stream.MEASURED))
    merged = [m for p in old for m in arrow.from_table(pq.read_table(p))]
    write_part(lake, Stream.MEASURED, "s-east-1", merged, 2)
    for p in old:
        p.unlink()
    dry = push(lake, url, site="east", settings=s3, dry_run=True)
    assert len(dry.uploaded) == 1 and len(dry.removed) == 2
    assert len(remote_keys(s3, f"compaction-{reader}")) == 3  # a dry run changes nothing
    done = push(lake, url, site="east", settings=s3)
    assert done.removed == dry.removed
    assert connect(url, s3, reader=reader).sql("SELECT count(*) FROM measured").fetchall() == [(8,)]  # type: ignore[arg-type]


def credentials(monkeypatch: pytest.MonkeyPatch, s3: S3Settings) -> None:
    for k, v in {"AWS_ACCESS_KEY_ID": s3.access_key, "AWS_SECRET_ACCESS_KEY": s3.secret_key, "AWS_ENDPOINT_URL": s3.endpoint_url}.items():
        monkeypatch.setenv(k, v)


def test_an_unreadable_part_never_enters_the_pool(
    tmp_path: Path, s3: S3Settings, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    lake = make_lake(tmp_path, "s-west-1", "P03")
    broken = layout.partition_dir(lake, Stream.MEASURED, "s-west-1") / layout.part_name(9_999, "logger", 9)
    broken.write_bytes(b"PAR1 truncated")
    credentials(monkeypatch, s3)
    code = main(["pool", "push", str(lake), f"s3://{BUCKET}/broken", "--site", "west"])
    out = capsys.readouterr().out
    assert code == 1
    assert f"skipped {broken}: not a readable Parquet file" in out
    assert "3 files uploaded" in out and "1 unreadable" in out
    assert not any(k.endswith(broken.name) for k in remote_keys(s3, "broken"))


def test_pool_sql_command(
    tmp_path: Path, s3: S3Settings, reader: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    credentials(monkeypatch, s3)
    url = f"s3://{BUCKET}/cli-{reader}"
    assert main(["pool", "push", str(make_lake(tmp_path, "s-cli-1", "P04")), url, "--site", "lab"]) == 0
    capsys.readouterr()
    assert main(["pool", "sql", url, "--reader", reader]) == 0
    out = capsys.readouterr().out
    assert "measured       site=lab" in out and "session=s-cli-1" in out and "8 rows" in out
    assert main(["pool", "sql", url, "SELECT count(*) AS n FROM trial", "--reader", reader]) == 0
    assert "1" in capsys.readouterr().out
