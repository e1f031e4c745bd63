"""The regulation's criteria on a grid, cell by cell, from per-episode outcomes.

UN R157 asks that the system avoid every collision its careful and competent (C&C) driver model
avoids; a cell is *preventable* when the reference configuration (`cc_driver`) avoids it on that
road, and a cell that is preventable and where a configuration collides is a *failure* of the
regulation's requirement, reported by name. *Must avoid* cells are those where the regulation
says a collision is never acceptable (R157's cut-in TTC rule, the lead-braking minimum time gap;
`pipeline.sim.families.r157`); a collision there is reported whatever the C&C model did.

Input: one row per episode (plan_eval's `episodes.csv`) with the run's `configuration`; grids
run each cell once, so a (road, configuration, family, cell) has one outcome. Output: the
per-cell verdicts, per-family summaries, the failures and the pass/fail matrix over a family's
two main axes (`GridParams.MAIN_AXES`).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from pipeline.errors import UserError

KEYS = ["road", "family", "cell"]
ROADS = {1.0: "dry", 0.6: "wet"}  # friction coefficient -> the report's name for the road


def road_of(mu: float) -> str:
    """'dry' (mu 1.0), 'wet' (0.6), else `mu=<value>`."""
    return ROADS.get(round(float(mu), 6), f"mu={float(mu):g}")


class CriteriaError(UserError, ValueError):
    """The outcomes cannot be judged (a missing reference, ambiguous or mismatched cells)."""


def cell_outcomes(episodes: pd.DataFrame) -> pd.DataFrame:
    """Episode rows -> one row per (road, configuration, family, cell): `collided` (any collision),
    `must_avoid` (True/False, NaN where the catalogue has no rule) and the cell's values."""
    need = {"configuration", "family", "cell", "success", "collision", "friction_coefficient"}
    missing = sorted(need - set(episodes.columns))
    if missing:
        raise CriteriaError(f"the episode rows lack {missing}: not plan_eval's episodes.csv of a grid?")
    rows = episodes[episodes["cell"].fillna("").astype(str) != ""].copy()
    rows["road"] = rows["friction_coefficient"].map(road_of)
    rows["collided"] = rows["collision"].fillna("").astype(str) != ""
    dup = rows.duplicated(["road", "configuration", "family", "cell"], keep=False)
    if dup.any():
        first = rows[dup].iloc[0]
        raise CriteriaError(
            f"configuration {first['configuration']!r} ran cell {first['family']}/{first['cell']} on the {first['road']} road "
            "more than once: give one run per configuration, family and road"
        )
    rows["must_avoid"] = rows["must_avoid"].map(_tri) if "must_avoid" in rows else float("nan")
    return rows.reset_index(drop=True)


def _tri(value):
    """The CSV's must_avoid: True / False, or NaN where the catalogue gives no rule. Read back
    and joined with a run whose column is all empty, True / False arrive as 1.0 / 0.0."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, float, np.number)):
        return float("nan") if math.isnan(value) else bool(value)
    text = str(value).strip().lower()
    return True if text == "true" else False if text == "false" else float("nan")


def verdicts(outcomes: pd.DataFrame, reference: str) -> pd.DataFrame:
    """Per (road, family, cell, configuration): `collided`, `preventable` (the reference avoids the
    cell on that road), `failure` (preventable and collided), `must_avoid`, `must_avoid_collision`,
    `extra` (avoided where the reference collides). Every (road, family) must have the
    reference's run, over the same cells."""
    ref = outcomes[outcomes["configuration"] == reference]
    if ref.empty:
        raise CriteriaError(f"regulatory.reference: no runs of configuration {reference!r} (configurations: {sorted(outcomes['configuration'].unique())})")
    prevent = ref.set_index(KEYS)["collided"].rename("reference_collided")
    out = outcomes.join(prevent, on=KEYS)
    unjudged = out[out["reference_collided"].isna()]
    if not unjudged.empty:
        first = unjudged.iloc[0]
        raise CriteriaError(
            f"regulatory.reference: {reference!r} has no outcome for {first['family']}/{first['cell']} on the "
            f"{first['road']} road ({len(unjudged)} cells of other configurations unjudged): run it on the same grid"
        )
    out["preventable"] = ~out["reference_collided"].astype(bool)
    out["failure"] = out["preventable"] & out["collided"]
    out["must_avoid_collision"] = (out["must_avoid"] == True) & out["collided"]  # noqa: E712 (NaN: no rule)
    out["extra"] = ~out["collided"] & ~out["preventable"]
    return out.drop(columns=["reference_collided"])


def summary(judged: pd.DataFrame) -> pd.DataFrame:
    """Per (road, family, configuration): cells, avoided, preventable (the reference avoids),
    failures, extra (avoided beyond the reference), must-avoid cells and collisions in them."""
    groups = judged.groupby(["road", "family", "configuration"], sort=False)
    return groups.agg(
        cells=("cell", "size"),
        avoided=("collided", lambda c: int((~c).sum())),
        preventable=("preventable", "sum"),
        failures=("failure", "sum"),
        extra=("extra", "sum"),
        must_avoid=("must_avoid", lambda m: int((m == True).sum())),  # noqa: E712
        must_avoid_collisions=("must_avoid_collision", "sum"),
    ).reset_index()


def failures(judged: pd.DataFrame, configuration: str) -> pd.DataFrame:
    """The cells `configuration` collides in and the reference avoids: road, family, cell, what
    was hit."""
    rows = judged[(judged["configuration"] == configuration) & judged["failure"]]
    return rows[["road", "family", "cell", "collision"]].reset_index(drop=True)


def matrix(judged: pd.DataFrame, road: str, family: str, configuration: str, axes: tuple[str, str]) -> pd.DataFrame:
    """The pass/fail matrix over a family's two main axes: rows `axes[0]`, columns `axes[1]`, each
    entry (avoided, cells, failures) over the cells of the other axes."""
    rows = judged[(judged["road"] == road) & (judged["family"] == family) & (judged["configuration"] == configuration)]
    a, b = (f"cell.{axis}" for axis in axes)
    grouped = rows.groupby([a, b]).agg(avoided=("collided", lambda c: int((~c).sum())), cells=("cell", "size"), failures=("failure", "sum"))
    return grouped.reset_index().rename(columns={a: axes[0], b: axes[1]})


def target_checks(table: pd.DataFrame, judged: pd.DataFrame, candidate: str, reference: str, baseline: str) -> list[dict]:
    """The targets for `candidate` from the `summary` table: on the dry road no failure in
    any family and more cells avoided than the reference in all (and per family); on the wet road
    at least the reference's count in each family; the `baseline` (keep/keep) collides in every
    must-avoid cell. One dict per check: road, scope, what, measured, met."""
    checks = []
    mine = table[table["configuration"] == candidate]
    ref = table[table["configuration"] == reference].set_index(["road", "family"])
    for road, rows in mine.groupby("road", sort=False):
        per = rows.set_index("family")
        if road == "dry":
            for family, r in per.iterrows():
                checks.append(dict(road=road, scope=family, what="no cell the C&C model avoids is lost",
                                   measured=f"{int(r.failures)} of {int(r.preventable)} lost", met=int(r.failures) == 0))  # fmt: skip
            total, ref_total = int(per["avoided"].sum()), int(ref.loc[road]["avoided"].sum())
            checks.append(dict(road=road, scope="all families", what="strictly more cells avoided than the C&C model",
                               measured=f"{total} against {ref_total}", met=total > ref_total))  # fmt: skip
        else:
            for family, r in per.iterrows():
                theirs = int(ref.loc[(road, family), "avoided"])
                checks.append(dict(road=road, scope=family, what="at least as many cells avoided as the C&C model",
                                   measured=f"{int(r.avoided)} against {theirs}", met=int(r.avoided) >= theirs))  # fmt: skip
    base = judged[(judged["configuration"] == baseline) & (judged["must_avoid"] == True)]  # noqa: E712
    for (road, family), rows in base.groupby(["road", "family"], sort=False):
        hit = int(rows["collided"].sum())
        checks.append(dict(road=road, scope=family, what=f"{baseline} collides in every must-avoid cell",
                           measured=f"{hit} of {len(rows)}", met=hit == len(rows)))  # fmt: skip
    return checks
