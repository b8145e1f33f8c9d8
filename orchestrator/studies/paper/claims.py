"""The paper's claims (docs/design.md §8.1), each evaluated from our numbers with a stated
criterion.

Claims about the tables are also evaluated on the published tables, to show whether the
paper's own numbers satisfy the criterion as we read it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

from orchestrator.studies.paper.cases import (
    ACTIVATIONS,
    GAMMAS,
    NOISES,
    PAPER_TABLE2,
    PAPER_TABLE3,
    TABLE3_GAMMA,
    TRANSIENT_S,
    case_name,
)
from orchestrator.studies.paper.tables import ours
from orchestrator.studies.sweep import CaseResult

BELLOW_RANGE_MM = (160.0, 240.0)
BELLOW_TOLERANCE_MM = 5.0        # "about": half the 10 mm grid spacing of the paper's Fig. 8b
BASE_FEW_MM = (0.5, 10.0)        # "a few mm", as the span of the paper's Figs. 8c and 9c
RMSE = ("position_rmse_mm", "orientation_rmse_rad")

# (metric, activation, gamma, noise) -> value, or None when missing
Lookup = Callable[[str, str, float, str], float | None]


@dataclass
class Claim:
    key: str
    claim: str
    criterion: str
    evidence: str
    holds: bool | None            # None: a run it needs failed
    paper: bool | None = None     # the same criterion on the published tables (None: n/a)

    def verdict(self) -> str:
        return {True: "holds", False: "does not hold", None: "not evaluated"}[self.holds]


def our_lookup(runs: Mapping[str, CaseResult]) -> Lookup:
    def get(metric, activation, gamma, noise):
        return ours(runs, case_name("main", "circle", activation, gamma, noise), metric)
    return get


def paper_lookup(metric, activation, gamma, noise):
    """The published Tables 2 and 3."""
    if noise == "none":
        return PAPER_TABLE2[(metric, activation)][GAMMAS.index(gamma)]
    if gamma == TABLE3_GAMMA:
        return PAPER_TABLE3[(metric, activation)][NOISES.index(noise)]
    return None


def _all(values) -> bool | None:
    values = list(values)
    return None if any(v is None for v in values) else all(values)


def _less(a, b) -> bool | None:
    return None if a is None or b is None else a < b


def _falls(values) -> bool | None:
    if any(v is None for v in values):
        return None
    return all(b < a for a, b in zip(values, values[1:], strict=False))


# --- claims on the tables -------------------------------------------------------------------
def psaf_beats_laf(get: Lookup) -> bool | None:
    return _all(_less(get(m, "psaf", g, "none"), get(m, "laf", g, "none"))
                for m in RMSE for g in GAMMAS)


def error_falls_with_gamma(get: Lookup) -> bool | None:
    return _all(_falls([get(m, a, g, "none") for g in GAMMAS]) for m in RMSE for a in ACTIVATIONS)


def psaf_lower_under_noise(get: Lookup) -> bool | None:
    return _all(_less(get(m, "psaf", TABLE3_GAMMA, n), get(m, "laf", TABLE3_GAMMA, n))
                for m in RMSE for n in NOISES[1:])


def psaf_smaller_noise_increase(get: Lookup) -> bool | None:
    def increase(m, a, n):
        noisy, clean = get(m, a, TABLE3_GAMMA, n), get(m, a, TABLE3_GAMMA, "none")
        return None if noisy is None or clean is None else noisy - clean
    return _all(_less(increase("position_rmse_mm", "psaf", n),
                      increase("position_rmse_mm", "laf", n)) for n in NOISES[1:])


def _table_evidence(get: Lookup, metric: str, noises=("none",), gammas=GAMMAS) -> str:
    parts = []
    for a in ACTIVATIONS:
        cells = [f"{_fmt(get(metric, a, g, n))}" for n in noises for g in gammas]
        parts.append(f"{a.upper()} {', '.join(cells)}")
    return "; ".join(parts)


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.4g}"


def table_claims(runs: Mapping[str, CaseResult]) -> list[Claim]:
    get = our_lookup(runs)
    gammas = ", ".join(f"{g:g}" for g in GAMMAS)
    noise_cells = (TABLE3_GAMMA,)
    return [
        Claim("psaf_beats_laf", "PSAF beats LAF at every gamma (Table 2).",
              f"PSAF RMSE < LAF RMSE, position and orientation, at gamma = {gammas}.",
              "position RMSE (mm): " + _table_evidence(get, RMSE[0])
              + "; orientation RMSE (rad): " + _table_evidence(get, RMSE[1]),
              psaf_beats_laf(get), psaf_beats_laf(paper_lookup)),
        Claim("error_falls_with_gamma", "The error falls as gamma grows (Table 2, Fig. 10).",
              f"RMSE strictly decreasing over gamma = {gammas}, position and orientation, "
              "LAF and PSAF.",
              "see Table 2", error_falls_with_gamma(get), error_falls_with_gamma(paper_lookup)),
        Claim("psaf_lower_under_noise",
              "PSAF is more robust under both kinds of noise (Table 3, Figs. 12-13).",
              f"PSAF RMSE < LAF RMSE at gamma = {TABLE3_GAMMA:g}, position and orientation, "
              "under sinusoidal and under abrupt noise.",
              "position RMSE (mm) sinusoidal, abrupt: "
              + _table_evidence(get, RMSE[0], NOISES[1:], noise_cells)
              + "; orientation RMSE (rad): "
              + _table_evidence(get, RMSE[1], NOISES[1:], noise_cells),
              psaf_lower_under_noise(get), psaf_lower_under_noise(paper_lookup)),
        Claim("psaf_smaller_noise_increase",
              "PSAF is more robust under noise, read as: the noise raises its error less.",
              "position RMSE(noise) - RMSE(no noise) smaller for PSAF than for LAF, "
              "both noises.",
              "position RMSE (mm) none, sinusoidal, abrupt: "
              + _table_evidence(get, RMSE[0], NOISES, noise_cells),
              psaf_smaller_noise_increase(get), psaf_smaller_noise_increase(paper_lookup)),
    ]


# --- claims on the figures (single runs) ----------------------------------------------------
def _run(runs, shape, activation="laf", noise="none") -> CaseResult | None:
    run = runs.get(case_name("main", shape, activation, TABLE3_GAMMA, noise))
    return run if run is not None and run.ok else None


def bound_claims(runs: Mapping[str, CaseResult]) -> list[Claim]:
    """Figs. 8d-e and 9d-e: the largest error stays below a bound, over the whole run and
    after the initial transient (t >= TRANSIENT_S)."""
    claims = []
    for shape, fig, pos_mm, ori_rad in (("circle", 8, 1.0, 2e-3), ("clover", 9, 0.5, 4e-4)):
        run = _run(runs, shape)
        windows = (("over the whole run", ""), (f"for t >= {TRANSIENT_S:g} s", "_after_transient"))
        for window, suffix in windows:
            s = run.summary if run else {}
            p, o = s.get(f"position_max{suffix}_mm"), s.get(f"orientation_max{suffix}_rad")
            claims.append(Claim(
                f"{shape}_laf_bounds{suffix}",
                f"{shape.capitalize()} with LAF (gamma = {TABLE3_GAMMA:g}): position error "
                f"< {pos_mm:g} mm and orientation error < {ori_rad:g} rad (Fig. {fig}d-e).",
                f"max ‖e_p‖ < {pos_mm:g} mm and max ‖e_o‖ < {ori_rad:g} rad, {window}.",
                f"max ‖e_p‖ = {_fmt(p)} mm, max ‖e_o‖ = {_fmt(o)} rad"
                + (f" (largest single component {_fmt(s.get('position_component_max_mm'))} mm, "
                   f"‖e_p(0)‖ = {_fmt(s.get('position_e0_mm'))} mm)" if not suffix else ""),
                _all([_less(p, pos_mm), _less(o, ori_rad)])))
    return claims


def workspace_claims(runs: Mapping[str, CaseResult]) -> list[Claim]:
    """Figs. 8b-c and 9b-c: bellow lengths and base displacement."""
    lo, hi = BELLOW_RANGE_MM
    tol = BELLOW_TOLERANCE_MM
    mains = [r for r in runs.values() if r.case.swept.get("variant") == "main"]
    ok = [r for r in mains if r.ok]
    qmin = min((r.summary["bellow_min_mm"] for r in ok), default=None)
    qmax = max((r.summary["bellow_max_mm"] for r in ok), default=None)
    bellows = None if len(ok) < len(mains) or qmin is None else (
        qmin >= lo - tol and qmax <= hi + tol)
    shapes = {shape: _run(runs, shape) for shape in ("circle", "clover")}
    base = {k: r.summary.get("base_displacement_max_mm") if r else None
            for k, r in shapes.items()}
    a, b = BASE_FEW_MM
    return [
        Claim("bellows_in_range", "The bellows stay within about 160-240 mm (Figs. 8b, 9b).",
              f"every bellow in every main run within [{lo - tol:g}, {hi + tol:g}] mm "
              f"({lo:g}-{hi:g} mm, 'about' = ±{tol:g} mm).",
              f"range over all runs {_fmt(qmin)}-{_fmt(qmax)} mm", bellows),
        Claim("base_moves_few_mm", "The base moves a few mm (Figs. 8c, 9c).",
              f"max base displacement within [{a:g}, {b:g}] mm for the circle and the clover "
              "(LAF, no noise).",
              ", ".join(f"{k} {_fmt(v)} mm" for k, v in base.items()),
              _all(None if v is None else a <= v <= b for v in base.values())),
    ]


def evaluate_claims(runs: Mapping[str, CaseResult]) -> list[Claim]:
    return bound_claims(runs) + workspace_claims(runs) + table_claims(runs)


def claims_json(claims: list[Claim]) -> list[dict[str, Any]]:
    return [{**asdict(c), "verdict": c.verdict()} for c in claims]
