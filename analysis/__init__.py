"""Analysis of the lake: DuckDB views, the paper's metrics and statistics, reports."""
