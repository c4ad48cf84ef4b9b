"""The logger stage: every message of a session into the lake, nothing received lost.

Its core is the lake itself (:mod:`teleassist.lake`: the write-ahead log, landing
segments into Parquet exactly once, compaction); here are its configuration
(:mod:`.config`, ``[services.logger]``) and the service shell (:mod:`.service`).
"""
