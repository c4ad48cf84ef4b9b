"""The lake: every bus message of every session, as Hive-partitioned Parquet.

See :mod:`teleassist.lake.layout` for where files go and
:mod:`teleassist.lake.arrow` for how a message becomes a row.
"""
