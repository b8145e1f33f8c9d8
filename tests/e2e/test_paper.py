"""``znn-cosim paper --quick`` end to end through the FMUs: every file is written, and the
report's verdicts follow from the numbers in its own JSON tables."""

from __future__ import annotations

import json
import re

import pytest

from orchestrator.cli import main
from orchestrator.studies.paper.cases import ACTIVATIONS, GAMMAS, NOISES, PAPER_TABLE2

TABLES = ["table2", "table3", "table2-causal", "table3-causal", "table2-h0.5ms",
          "table3-h0.5ms", "table2-fixedJ", "formulations"]
FIGURES = ["fig08_circle_laf", "fig09_clover_laf", "fig10_gamma", "fig11_none",
           "fig12_sinusoidal", "fig13_abrupt"]


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    folder = tmp_path_factory.mktemp("paper")
    assert main(["paper", "--quick", "--out", str(folder), "-q"]) == 0
    return folder


def test_every_file_is_written(out):
    for stem in TABLES:
        for ext in ("md", "csv", "json"):
            assert (out / f"{stem}.{ext}").stat().st_size > 0, f"{stem}.{ext}"
    for stem in FIGURES:
        png = (out / f"{stem}.png").read_bytes()
        assert png.startswith(b"\x89PNG") and len(png) < 200_000, stem
    for name in ("REPORT.md", "claims.json", "runs.csv", "runs.json"):
        assert (out / name).stat().st_size > 0
    report = (out / "REPORT.md").read_text()
    assert "through the FMI 2.0 co-simulation" in report and "Quick mode" in report
    assert all(r["status"] == "ok" for r in json.loads((out / "runs.json").read_text()))


def test_cells_carry_paper_ours_and_ratio(out):
    rows = json.loads((out / "table2.json").read_text())
    assert len(rows) == 2 * len(ACTIVATIONS) * len(GAMMAS)
    for row in rows:
        assert row["paper"] == PAPER_TABLE2[(row["metric"], row["activation"])][
            GAMMAS.index(row["gamma"])]
        assert row["ratio"] == pytest.approx(row["ours"] / row["paper"])


def falls_with_gamma(rows) -> bool:
    """Recomputed here from table2.json: RMSE strictly decreasing in gamma, every row."""
    series = {}
    for row in sorted(rows, key=lambda r: r["gamma"]):
        series.setdefault((row["metric"], row["activation"]), []).append(row["ours"])
    return all(b < a for v in series.values() for a, b in zip(v, v[1:], strict=False))


def psaf_beats_laf(rows) -> bool:
    cell = {(r["metric"], r["activation"], r["gamma"]): r["ours"] for r in rows}
    return all(cell[(m, "psaf", g)] < cell[(m, "laf", g)] for m, _, g in cell)


@pytest.mark.parametrize("key, recompute", [("error_falls_with_gamma", falls_with_gamma),
                                            ("psaf_beats_laf", psaf_beats_laf)])
def test_verdicts_follow_from_the_json(out, key, recompute):
    rows = json.loads((out / "table2.json").read_text())
    claims = {c["key"]: c for c in json.loads((out / "claims.json").read_text())}
    expected = "holds" if recompute(rows) else "does not hold"
    assert claims[key]["verdict"] == expected
    report = (out / "REPORT.md").read_text()
    line = next(ln for ln in report.splitlines() if ln.startswith(f"| {claims[key]['claim']}"))
    assert re.search(rf"\*\*{expected}\*\*", line)


def test_formulations_sit_side_by_side(out):
    """Each cell of formulations.json is the Table 2/3 cell of the paper formulation beside
    the same cell of the causal tables, with the published value and their difference."""
    rows = json.loads((out / "formulations.json").read_text())
    assert len(rows) == 2 * len(ACTIVATIONS) * (len(GAMMAS) + len(NOISES) + 1)
    for number, column in (("2", "gamma"), ("3", "noise")):
        main = json.loads((out / f"table{number}.json").read_text())
        causal = json.loads((out / f"table{number}-causal.json").read_text())
        mine = [r for r in rows if r["table"] == number]
        assert len(mine) == len(main) == len(causal)
        for f, m, c in zip(mine, main, causal, strict=True):
            assert (f["metric"], f["activation"]) == (m["metric"], m["activation"])
            assert m[column] == c[column] and f["published"] == m["paper"] == c["paper"]
            assert (f["paper_formulation"], f["causal"]) == (m["ours"], c["ours"])
    for f in rows:
        assert f["rel_diff"] == pytest.approx(f["causal"] / f["paper_formulation"] - 1)
    worst = max(abs(f["rel_diff"]) for f in rows)
    report = (out / "REPORT.md").read_text()
    assert f"over the {len(rows)} cells: {100 * worst:.3g} %" in report
    runs = {r["case"]: r for r in json.loads((out / "runs.json").read_text())}
    assert runs["causal-circle-psaf-g5-none"]["scenario"] == "paper_circle_causal"
