"""The planar biped study's finding checked on a sweep's gaits: ratios of mean steps between the gaits per terrain,
S_4cm against 10x Nominal, the most efficient gait on flat ground, and whether each design met its constraints.
Rows of verdicts; the HTML is ``studies.planar_biped.report``'s."""

from __future__ import annotations

from .published import STUDY_EFFICIENCY, STUDY_STEPS


def finding_rows(rows: list[dict], eff: dict, gaits: list[str]) -> list[dict]:
    """The study's finding, ours beside theirs: the ratios of mean steps between the gaits per terrain type,
    whether S_4cm reaches at least 10x Nominal's, and which gait is the most efficient on flat ground.
    Empty unless the sweep holds each of Nominal, NS_4cm and S_4cm exactly once."""
    names = ("Nominal", "NS_4cm", "S_4cm")
    if any(gaits.count(n) != 1 for n in names):
        return []
    mean = {(r["terrain"], r["gait"]): r["mean (ours)"] for r in rows}
    design = {r["gait"]: r["design within its constraints"] for r in rows}
    outside = [n for n in names if design[n].startswith("no:")]

    checks = []
    for kind in dict.fromkeys(r["terrain"] for r in rows):
        # a replayed course has no study figures to compare with
        if not all((kind, n) in mean and (kind, n) in STUDY_STEPS for n in names):
            continue
        for a, b in (("S_4cm", "Nominal"), ("S_4cm", "NS_4cm"), ("NS_4cm", "Nominal")):
            theirs = STUDY_STEPS[kind, a][0] / STUDY_STEPS[kind, b][0]
            if mean[kind, b] <= 0:  # every trial fell in its first step: no ratio
                ours, holds = "-", f"- ({b} took no step)"
            else:
                ours = mean[kind, a] / mean[kind, b]
                if (a, b) == ("S_4cm", "Nominal"):
                    holds = "yes (at least 10x)" if ours >= 10.0 else "no (below 10x)"
                    if {a, b} & set(outside):  # the figure is of a design the constraints do not admit
                        holds += (
                            f", of {' and '.join(n for n in (a, b) if n in outside)} designed outside its constraints"
                        )
                else:
                    holds = "same side of 1" if (ours > 1.0) == (theirs > 1.0) else "no: the other side of 1"
            checks.append(
                {"terrain": kind, "quantity": f"mean steps, {a} / {b}", "ours": ours, "study": theirs, "holds?": holds}
            )
        ours = mean[kind, "S_4cm"] / STUDY_STEPS[kind, "S_4cm"][0]
        checks.append(
            {
                "terrain": kind,
                "quantity": "mean steps of S_4cm, ours / the study's",
                "ours": ours,
                "study": 1.0,
                "holds?": "-",
            }
        )
    checks.append(
        {
            "terrain": "-",
            "quantity": "every gait designed within its constraints (design.gait.constraint_tolerance)",
            "ours": "; ".join(f"{n}: {design[n]}" for n in names),
            "study": "yes (the study's gaits are feasible)",
            "holds?": f"no: {', '.join(outside)} outside, so the figures above are of "
            f"{'that design as it' if len(outside) == 1 else 'those designs as they'} stopped"
            if outside
            else "yes"
            if all(design[n] == "yes" for n in names)
            else "not recorded",
        }
    )
    flat = eff.get(0.0, {})
    if all(flat.get(n) is not None for n in names):
        best = min(names, key=lambda n: flat[n])
        checks.append(
            {
                "terrain": "flat",
                "quantity": "most efficient gait (least J0 at 0 cm per step)",
                "ours": best,
                "study": "Nominal",
                "holds?": "yes" if best == "Nominal" else "no",
            }
        )
        for n in ("NS_4cm", "S_4cm"):
            theirs = STUDY_EFFICIENCY[0.0][n] / STUDY_EFFICIENCY[0.0]["Nominal"]
            checks.append(
                {
                    "terrain": "flat",
                    "quantity": f"J0, {n} / Nominal",
                    "ours": flat[n] / flat["Nominal"],
                    "study": theirs,
                    "holds?": "above 1, as in the study" if flat[n] > flat["Nominal"] else "no",
                }
            )
    return checks
