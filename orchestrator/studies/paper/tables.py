"""Tables 2 and 3: our RMSE beside the published value and their ratio, in three formats."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.studies.paper.cases import (
    ACTIVATIONS,
    GAMMAS,
    NOISES,
    PAPER_TABLE2,
    PAPER_TABLE3,
    TABLE3_GAMMA,
    case_name,
)
from orchestrator.studies.sweep import CaseResult, write_table

METRICS = {"position_rmse_mm": "Position RMSE (mm)",
           "orientation_rmse_rad": "Orientation RMSE (rad)"}


@dataclass(frozen=True)
class TableLayout:
    """Which runs fill a table: rows are (metric, activation), columns gamma or noise."""

    number: int
    title: str
    column: str                    # "gamma" or "noise"
    columns: tuple
    published: Mapping[tuple[str, str], tuple[float, ...]]

    def run(self, variant: str, activation: str, col) -> str:
        """The case name behind one cell."""
        if self.column == "gamma":
            return case_name(variant, "circle", activation, col, "none")
        return case_name(variant, "circle", activation, TABLE3_GAMMA, col)


TABLE2 = TableLayout(2, "Circle path, no noise, RMSE for different gamma", "gamma", GAMMAS,
                     PAPER_TABLE2)
TABLE3 = TableLayout(3, f"Circle path, gamma = {TABLE3_GAMMA:g}, RMSE for different noises",
                     "noise", NOISES, PAPER_TABLE3)


def by_name(results: Sequence[CaseResult]) -> dict[str, CaseResult]:
    return {r.case.name: r for r in results}


def ours(runs: Mapping[str, CaseResult], name: str, metric: str) -> float | None:
    """A summary value of a run, or None when the run failed or is missing."""
    run = runs.get(name)
    return run.summary.get(metric) if run is not None and run.ok else None


def table_rows(layout: TableLayout, runs: Mapping[str, CaseResult],
               variant: str = "main") -> list[dict[str, Any]]:
    """Long format: one row per cell with paper, ours and ours / paper."""
    rows = []
    for metric in METRICS:
        for activation in ACTIVATIONS:
            published = layout.published[(metric, activation)]
            for col, paper in zip(layout.columns, published, strict=True):
                value = ours(runs, layout.run(variant, activation, col), metric)
                rows.append({"table": layout.number, "variant": variant, "metric": metric,
                             "activation": activation, layout.column: col, "paper": paper,
                             "ours": value,
                             "ratio": None if value is None else value / paper})
    return rows


def markdown(layout: TableLayout, rows: Sequence[dict[str, Any]], caption: str) -> str:
    """Cells read ``ours / paper (ours ÷ paper)``."""
    names = [f"gamma = {c:g}" if layout.column == "gamma" else c for c in layout.columns]
    head = f"| | | {' | '.join(names)} |"
    lines = [f"**Table {layout.number}{caption}.** {layout.title}; cells: ours / paper "
             "(ours ÷ paper).", "", head, "|---|---|" + "---|" * len(layout.columns)]
    for metric, label in METRICS.items():
        for activation in ACTIVATIONS:
            cells = [_cell(r) for r in rows
                     if r["metric"] == metric and r["activation"] == activation]
            lines.append(f"| {label} | {activation.upper()} | {' | '.join(cells)} |")
    return "\n".join(lines) + "\n"


def _cell(row: Mapping[str, Any]) -> str:
    if row["ours"] is None:
        return f"failed / {row['paper']:g}"
    return f"{row['ours']:.4g} / {row['paper']:g} ({row['ratio']:.2f}×)"


def write_tables(runs: Mapping[str, CaseResult], out: Path) -> dict[str, str]:
    """Tables 2 and 3 (h = 1 ms), their h = 0.5 ms versions and Table 2 with J fixed.

    Returns the Markdown of each, keyed by file stem, for the report.
    """
    variants = (("main", "", (TABLE2, TABLE3)),
                ("h0.5ms", " at h = 0.5 ms", (TABLE2, TABLE3)),
                ("fixedJ", " with J fixed at J(0) (no Eq. 26 update)", (TABLE2,)))
    texts = {}
    for variant, caption, layouts in variants:
        for layout in layouts:
            stem = f"table{layout.number}" + ("" if variant == "main" else f"-{variant}")
            rows = table_rows(layout, runs, variant)
            write_table(rows, out, stem)
            texts[stem] = markdown(layout, rows, caption)
            (out / f"{stem}.md").write_text(texts[stem])
    return texts
