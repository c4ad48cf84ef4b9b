"""Analysis of the lake: DuckDB views, the paper's metrics and statistics, reports.

- :mod:`.views`: ``connect(lake)``, a DuckDB connection with one view per stream plus sessions, trials and trial_metrics;
- :mod:`.frames`: Polars access (``scan`` a stream lazily, a ``view`` as a frame);
- :mod:`.metrics`: the per-trial metrics and the per-condition summary;
- :mod:`.stats`: Kruskal-Wallis + Conover-Holm on pooled trials, Friedman + Conover (or Wilcoxon) per participant;
- :mod:`.questionnaires`: NASA-TLX raw and weighted (blanks flagged), Likert +3 … −3, rankings;
- :mod:`.plots` and :mod:`.report`: the Figure 6-8 style PNGs and ``teleassist analyze``'s outputs.
"""
