"""Tables 2 and 3: our RMSE beside the published value and their ratio, in three formats;
and the two formulations (paper wiring, causal) side by side."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.studies.paper.cases import (
    ACTIVATIONS,
    AGREE,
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


def formulation_rows(runs: Mapping[str, CaseResult]) -> list[dict[str, Any]]:
    """Every cell of Tables 2-3 and the clover runs in both formulations: published,
    ``paper_formulation`` (ZnnController fed the plant's Pa_dot, Pa_ddot), ``causal``
    (CausalZnnController) and ``rel_diff`` = causal / paper_formulation - 1."""
    rows = []
    for layout in (TABLE2, TABLE3):
        main, causal = table_rows(layout, runs, "main"), table_rows(layout, runs, "causal")
        for m, c in zip(main, causal, strict=True):
            rows.append({"table": str(layout.number), "path": "circle", "metric": m["metric"],
                         "activation": m["activation"],
                         "column": f"{layout.column} = {m[layout.column]:g}"
                         if layout.column == "gamma" else m[layout.column],
                         "published": m["paper"], "paper_formulation": m["ours"],
                         "causal": c["ours"]})
    for metric in METRICS:
        for activation in ACTIVATIONS:
            cells = [ours(runs, case_name(v, "clover", activation, TABLE3_GAMMA, "none"), metric)
                     for v in ("main", "causal")]
            rows.append({"table": "clover", "path": "clover", "metric": metric,
                         "activation": activation, "column": f"gamma = {TABLE3_GAMMA:g}",
                         "published": None, "paper_formulation": cells[0], "causal": cells[1]})
    for r in rows:
        a, b = r["paper_formulation"], r["causal"]
        r["rel_diff"] = None if a is None or b is None else b / a - 1
    return rows


def largest_difference(rows: Sequence[Mapping[str, Any]]) -> float | None:
    """The largest |rel_diff| over the cells, None when a cell is missing (a failed run)."""
    diffs = [r["rel_diff"] for r in rows]
    return None if not diffs or None in diffs else max(abs(d) for d in diffs)


def formulations_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    worst = largest_difference(rows)
    if worst is None:
        verdict = "Some cell is missing (a run failed), so the formulations are not compared."
    else:
        n_out = sum(abs(r["rel_diff"]) > AGREE for r in rows)
        verdict = (f"Largest |causal ÷ paper formulation - 1| over the {len(rows)} cells: "
                   f"{100 * worst:.3g} %; {n_out} cells differ by more than "
                   f"{100 * AGREE:g} %.")
    lines = ["**Both formulations.** Paper formulation: `ZnnController`, Eq. 26 fed the "
             "plant's ideal `Pa_dot`, `Pa_ddot` (scenarios `paper_circle`, `paper_clover`). "
             "Causal: `CausalZnnController`, Eq. 26 fed only the sampled `Pa` and `q` "
             "(`paper_circle_causal`, `paper_clover_causal`). Same h = 1 ms and J(0) "
             "calibration. " + verdict, "",
             "| table | metric | activation | column | published | paper formulation | causal "
             "| causal ÷ paper formulation - 1 |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        diff = "n/a" if r["rel_diff"] is None else f"{100 * r['rel_diff']:+.3f} %"
        pub = "—" if r["published"] is None else f"{r['published']:g}"
        lines.append(f"| {r['table']} | {METRICS[r['metric']]} | {r['activation'].upper()} | "
                     f"{r['column']} | {pub} | {_num(r['paper_formulation'])} | "
                     f"{_num(r['causal'])} | {diff} |")
    return "\n".join(lines) + "\n"


def _num(v) -> str:
    return "failed" if v is None else f"{v:.6g}"


def write_tables(runs: Mapping[str, CaseResult], out: Path) -> dict[str, str]:
    """Tables 2 and 3 (h = 1 ms) in both formulations, their h = 0.5 ms versions, Table 2
    with J fixed, and the formulations side by side (``formulations``).

    Returns the Markdown of each, keyed by file stem, for the report.
    """
    variants = (("main", "", (TABLE2, TABLE3)),
                ("causal", ", causal formulation", (TABLE2, TABLE3)),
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
    rows = formulation_rows(runs)
    write_table(rows, out, "formulations")
    texts["formulations"] = formulations_markdown(rows)
    (out / "formulations.md").write_text(texts["formulations"])
    return texts
