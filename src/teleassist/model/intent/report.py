"""Files of an interface-inference evaluation: the table (CSV) and one confusion-matrix figure per method (matplotlib, Agg)."""

from __future__ import annotations

import csv
import io
from dataclasses import asdict, fields
from pathlib import Path

from teleassist.lake.layout import write_atomic
from teleassist.model.intent.evaluation import Evaluation, Score

TABLE = "interface_inference.csv"
COLUMNS = tuple(f.name for f in fields(Score))
"""participant, method, blows, accuracy, accuracy_hard, accuracy_soft, macro_f1, then test_blows and sample_accuracy."""


def table_csv(evaluation: Evaluation) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for s in evaluation.scores:
        w.writerow({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in asdict(s).items()})
    return buf.getvalue()


def write_report(evaluation: Evaluation, out: Path) -> list[Path]:
    """OUT/interface_inference.csv and OUT/confusion_<method>.png; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    text = table_csv(evaluation)
    written = [write_atomic(out / TABLE, lambda tmp: tmp.write_text(text))]
    columns = [*evaluation.labels, "none"]
    for method, m in evaluation.confusion.items():
        fig, ax = plt.subplots(figsize=(5.2, 4.2))
        ax.imshow(m, cmap="Blues")
        ax.set_xticks(range(len(columns)), columns, rotation=30, ha="right")
        ax.set_yticks(range(len(evaluation.labels)), evaluation.labels)
        ax.set_xlabel("recovered command (end of blow)")
        ax.set_ylabel("prompted command φi")
        total = int(m.sum())
        right = int(sum(m[i, i] for i in range(len(evaluation.labels))))
        ax.set_title(f"{method}: {right}/{total} blows", fontsize=10)
        for i in range(m.shape[0]):
            for j in range(m.shape[1]):
                if m[i, j]:
                    ax.text(j, i, str(m[i, j]), ha="center", va="center", color="white" if m[i, j] > m.max() / 2 else "black")
        fig.tight_layout()
        path = out / f"confusion_{method}.png"
        write_atomic(path, lambda tmp, fig=fig: fig.savefig(tmp, format="png", dpi=110))
        plt.close(fig)
        written.append(path)
    return written
