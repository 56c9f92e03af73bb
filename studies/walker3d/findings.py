"""The walker study's findings and statistics, from a sweep's job results: the ranking of the families against
the study's, CMA-ES over its seed (paired on the held-out patterns), Spearman's rank correlations with their exact
p-values, lower bounds where a search met no fall, and the energy findings of one run. Rows of verdicts; the
HTML is ``studies.walker3d.report``'s."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from .published import ENERGY, FAMILIES, FLOQUET_GSN_LQR, GROUND_HEIGHT, LEG_M, published, variant


def _n_capped(h: dict | None) -> int:
    """How many of a summary's searches met no fall up to evaluation.max_magnitude (``capped``: the evaluate
    summary's list of flags or the sweep index's count; 0 where a summary from before it was recorded has neither)."""
    c = (h or {}).get("capped") or 0
    return int(sum(c)) if isinstance(c, list) else int(c)


SINGLE_FAMILIES = ("step_width", "foot_placement", "ankle_roll", "pushoff")
REPLICATE_OVERRIDES = ("controller=", "design.cmaes.seed=")  # jobs differing in these alone are compared / averaged


def _figures(w: dict) -> dict[tuple[str, str], float]:
    """One walker job's tolerances by (gains, scored on): LQR and CMA-ES, on the design's own pattern(s) and on
    the held-out patterns (their mean), where the job has them."""
    seed = "regression" if w.get("seed_from") == "regression" else "LQR"  # a reduced-order law's seed: the regression
    out = {} if w["h_lqr"] is None else {(seed, "the design's pattern"): w["h_lqr"]}  # None: refused unsimulated
    if w.get("held_out_lqr"):
        out[seed, "held-out patterns"] = w["held_out_lqr"]["mean"]
    if w["gains_from"] == "cmaes":
        out["CMA-ES", "the design's pattern"] = w["h"]
        if w.get("held_out"):
            out["CMA-ES", "held-out patterns"] = w["held_out"]["mean"]
    return out


def _censored(w: dict) -> set[tuple[str, str]]:
    """The figures of ``_figures`` whose searches met no fall up to evaluation.max_magnitude on some pattern: lower
    bounds, which rank nothing. (The seed's own-pattern figure in a CMA-ES job is its generation 0, whose searches
    the index does not keep: marked where it is the largest magnitude tried, ``capped_seed``, so where every
    pattern's search met no fall.)"""
    seed = "regression" if w.get("seed_from") == "regression" else "LQR"
    out = set()
    if w.get("capped"):
        out.add(("CMA-ES" if w["gains_from"] == "cmaes" else seed, "the design's pattern"))
    if w["gains_from"] == "cmaes" and w.get("capped_seed"):
        out.add((seed, "the design's pattern"))
    if _n_capped(w.get("held_out_lqr")):
        out.add((seed, "held-out patterns"))
    if w["gains_from"] == "cmaes" and _n_capped(w.get("held_out")):
        out.add(("CMA-ES", "held-out patterns"))
    return out


def _undecided(families: list[str]) -> str:
    return (
        f"undecided: no fall up to evaluation.max_magnitude for {', '.join(families)} (a lower bound, not a tolerance)"
    )


def _ratio_bounds(num: float, den: float, num_low: bool, den_low: bool) -> tuple[float, float]:
    """The range a ratio of two tolerances can take where either is a lower bound (``*_low``: its search met no
    fall up to the cap, so the true tolerance is at least the figure, with no upper bound): (num / den, num / den)
    where neither is."""
    return (0.0 if den_low else _div(num, den)), (np.inf if num_low else _div(num, den))


def _div(a: float, b: float) -> float:
    """a / b of two tolerances: inf where only b is 0, NaN where both are (0 / 0 ranks nothing)."""
    if b > 0:
        return a / b
    return np.inf if a > 0 else np.nan


def _bounded(verdict, lo: float, hi: float, low: list[str]) -> str | None:
    """The verdict a ratio's whole range gives (``verdict`` is monotonic in the ratio, so its two ends decide), with
    the lower bounds named; None where the ends disagree: the bounds leave the comparison open."""
    if np.isnan(lo) or np.isnan(hi):
        return None
    at_lo, at_hi = verdict(lo), verdict(hi)
    if at_lo != at_hi:
        return None
    return f"{at_lo}, with {', '.join(low)} a lower bound"


def _bounded_text(ratio: float, lo: float, hi: float) -> str:
    """'ours' for a ratio of which a figure is a lower bound (so its range, from ``_ratio_bounds``, is open at one
    end or both): 'at least' or 'at most' it, or the figure of two bounds."""
    if lo > 0 and not np.isfinite(hi):
        return f"at least {_ratio(lo)}"
    if lo == 0 and np.isfinite(hi):
        return f"at most {_ratio(hi)}"
    return f"{_ratio(ratio)} (of lower bounds)"


def _paired_gain(ws: list[dict]) -> tuple[float, float, int, int] | None:
    """CMA-ES's tolerance less its seed's on the held-out patterns, pattern by pattern (both gains walk the same
    patterns), averaged over the CMA-ES jobs ``ws`` (replicates differing in the CMA-ES seed share the seed's gain):
    the mean difference, its standard error over the patterns, on how many patterns CMA-ES is higher, and of how
    many. None where a job lacks the per-pattern figures (a summary from before the index kept them) or the jobs'
    patterns differ."""
    diffs, patterns = [], None
    for w in ws:
        cma, seed = w.get("held_out") or {}, w.get("held_out_lqr") or {}
        if "per_pattern" not in cma or "per_pattern" not in seed or cma["patterns"] != seed["patterns"]:
            return None
        if patterns is not None and cma["patterns"] != patterns:
            return None
        patterns = cma["patterns"]
        diffs.append(np.subtract(cma["per_pattern"], seed["per_pattern"]))
    if not diffs or len(patterns) < 2:
        return None
    d = np.mean(diffs, axis=0)
    return float(d.mean()), float(d.std(ddof=1) / np.sqrt(len(d))), int((d > 0).sum()), len(d)


def _improvement_verdict(cma: float, seed: float, paired, scale: float, unit: str) -> str:
    """Whether CMA-ES improved on its seed: on held-out patterns (``paired`` from ``_paired_gain``) only where the
    mean paired difference exceeds twice its standard error; on a single pattern, where it is higher at all."""
    if paired is None:
        return "yes" if cma > seed else "no"
    d, se, higher, n = paired
    big = max(abs(d), se) * scale
    places = max(0, 2 - int(np.floor(np.log10(big)))) if big > 0 else 3  # 3 significant figures of the larger, both
    what = f"{d * scale:+.{places}f} ± {se * scale:.{places}f} {unit} paired, higher on {higher} of {n}"
    if d > 2.0 * se:
        return f"yes ({what})"
    if d > 0:
        return f"within 2 standard errors ({what})"
    return f"no ({what})"


def _ratio(x: float) -> str:
    return f"{x:.2f}" if np.isfinite(x) else "0 / 0" if np.isnan(x) else "inf"


def _ranking_verdict(ratio: float, other: str) -> str:
    if np.isnan(ratio):
        return f"no: neither push-off nor {other} tolerates any disturbance (0 / 0)"
    if ratio >= 2.0:
        return "yes (at least 2x)"
    if ratio > 1.0:
        return "push-off first, below 2x"
    return f"no: {other} ahead"


def spearman(a, b) -> tuple[float, float]:
    """Spearman's rank correlation of ``a`` and ``b`` (mean ranks for ties) and its exact two-sided p-value: the
    share of the n! orderings of b's ranks whose correlation is at least as far from 0 (a few families: n <= 8).
    With 5 families the smallest p is 2/120 = 0.017 (a correlation of +-1); with fewer than 5 no ordering reaches
    0.05."""
    from itertools import permutations

    from scipy.stats import rankdata

    ra, rb = rankdata(a), rankdata(b)  # ranks from 1, ties given their mean rank
    if len(ra) > 8:
        raise ValueError(f"spearman: the exact test enumerates n! orderings; n = {len(ra)} > 8")

    def rho(x, y):
        x, y = x - x.mean(), y - y.mean()
        d = np.sqrt((x @ x) * (y @ y))
        return float(x @ y / d) if d > 0 else 0.0

    r = rho(ra, rb)
    perms = [rho(ra, np.asarray(q)) for q in permutations(rb)]
    return r, float(np.mean([abs(q) >= abs(r) - 1e-12 for q in perms]))


def _study_correlations() -> dict[str, float]:
    """The study's rank correlations of the LQR tolerance (ground height, normal speed) with the largest closed-loop
    Floquet multiplier and with the gait sensitivity norm, over its five families (spec section 7: "neither
    correlates with the tolerance ranking")."""
    h = [GROUND_HEIGHT["normal"][f][0] for f in FAMILIES]
    return {
        name: spearman(h, [FLOQUET_GSN_LQR[f][i] for f in FAMILIES])[0]
        for i, name in enumerate(("largest closed-loop multiplier", "gait sensitivity norm"))
    }


def _correlation_checks(row: dict, families: dict[str, list[dict]], censored: dict) -> list[dict]:
    """The study's finding that neither the largest closed-loop Floquet multiplier nor the gait sensitivity norm
    ranks the families' tolerances, on one group's jobs: per kind of gain (LQR jobs, CMA-ES jobs), Spearman's
    rank correlation of each with the tolerance (held out where every family has it) over the families, with its
    exact p-value; 'no' where p < 0.05."""
    out = []
    for gains, kind in (("LQR", "lqr"), ("CMA-ES", "cmaes")):

        def finite(v):
            return v is not None and bool(np.isfinite(v))

        ws = {
            f: [
                w
                for w in families.get(f, [])
                if w["gains_from"] == kind and finite(w.get("gsn")) and finite(w.get("max_floquet"))
            ]
            for f in FAMILIES
        }  # NaN: a step of the norm's bout fell
        ws = {f: v for f, v in ws.items() if v}
        if len(ws) < 3:
            continue
        held = "held_out" if kind == "cmaes" else "held_out_lqr"
        scored = "held-out patterns" if all(w.get(held) for v in ws.values() for w in v) else "the design's pattern"
        h = [np.mean([w[held]["mean"] if scored == "held-out patterns" else w["h"] for w in v]) for v in ws.values()]
        low = [f for f in ws if (gains, scored) in censored.get(f, set())]
        study = (
            _study_correlations()
            if (gains, row["disturbance"], row["model"]) == ("LQR", "ground_height", "normal")
            else {}
        )
        for name, key in (("largest closed-loop multiplier", "max_floquet"), ("gait sensitivity norm", "gsn")):
            r, p = spearman(h, [np.mean([w[key] for w in v]) for v in ws.values()])
            if low:
                holds = _undecided(low)
            elif len(ws) < 5:
                holds = f"untested: {len(ws)} families (p < 0.05 needs 5)"
            else:
                holds = f"no: they rank together (p = {p:.3f})" if p < 0.05 else f"yes (p = {p:.2f})"
            out.append(
                {
                    **row,
                    "gains": gains,
                    "scored on": scored,
                    "quantity": f"rank correlation of the tolerance with the {name} (over {len(ws)} families)",
                    "ours": f"{r:+.2f} (p = {p:.3f})",
                    "study": f"{study[name]:+.2f}" if name in study else "-",
                    "holds?": holds,
                    "runs": "; ".join(f"{f}: {len(v)}" for f, v in ws.items() if len(v) > 1) or "1",
                }
            )
    return out


def finding_rows(jobs: list[dict]) -> list[dict]:
    """The study's findings, ours beside theirs, per model variant and disturbance (docs/studies/walker3d.md section
    7, the
    issue's figures to reach): push-off the best single family, by at least 2x over foot placement and over the next
    best, with LQR and with CMA-ES; CMA-ES above LQR for every family. Judged on each figure the jobs have: the
    tolerance on the design's own pattern and on the held-out patterns. Jobs that repeat a family in a group (a
    sweep over ``design.cmaes.seed``, say) count by their mean, with the spread over them shown."""
    walker = [res for res in jobs if res.get("walker_control")]
    # the overrides a group's jobs share beyond the family and the CMA-ES seed (a sweep over anything else, the
    # speed or CMA-ES's budget say, makes groups of its own); shown as the group's setting, less what all share
    setting = {
        id(res): tuple(o for o in res.get("job_overrides") or [] if not o.startswith(REPLICATE_OVERRIDES))
        for res in walker
    }
    shared = set.intersection(*(set(v) for v in setting.values())) if walker else set()
    groups: dict[tuple, dict[str, list[dict]]] = {}
    for res in walker:
        w = res["walker_control"]
        own = tuple(o for o in setting[id(res)] if o not in shared)
        groups.setdefault((w["variant"], w["disturbance"], own), {}).setdefault(w["family"], []).append(w)
    checks = []
    for (model, dist, own), families in sorted(groups.items()):
        # the model and disturbance columns say these already
        own = " ".join(o for o in own if not o.startswith(("disturbance=", "robot.params.gait="))) or "-"
        metres = next(iter(families.values()))[0]["unit"] == "m"
        scale, unit = (100.0 / LEG_M, "% of the leg") if metres else (1.0, "N s")
        per = {f: [_figures(w) for w in ws] for f, ws in families.items()}
        censored = {f: set().union(*(_censored(w) for w in ws)) for f, ws in families.items()}

        def lower_bounds(key, fams):
            """those of these families whose figure is a lower bound (a mean over jobs of which any is one is one)"""
            return [f for f in fams if key in censored.get(f, set())]

        figures = [
            k
            for k in (
                ("LQR", "the design's pattern"),
                ("LQR", "held-out patterns"),
                ("CMA-ES", "the design's pattern"),
                ("CMA-ES", "held-out patterns"),
            )
            if any(k in d for ds in per.values() for d in ds)
        ]

        def value(family, key):
            """mean over the family's jobs that have this figure, and how many (None if none)"""
            vs = [d[key] for d in per.get(family, []) if key in d]
            return (float(np.mean(vs)), vs) if vs else (None, [])

        def study(family, gains):
            return published(family, dist, "lqr" if gains == "LQR" else "cmaes", model)

        def runs(**values):
            """'1', or each figure averaged over several jobs: its name, how many, their range"""
            many = [
                f"{name}: {len(vs)} ({min(vs) * scale:.3g}-{max(vs) * scale:.3g})"
                for name, vs in values.items()
                if len(vs) > 1
            ]
            return "; ".join(many) or "1"

        for gains, scored in figures:
            key = (gains, scored)
            vals = {f: value(f, key) for f in SINGLE_FAMILIES}
            have = {f: v for f, (v, _) in vals.items() if v is not None}
            row = {"model": model, "disturbance": dist, "setting": own, "gains": gains, "scored on": scored}
            if "pushoff" in have and len(have) >= 2:
                best = max(have, key=have.get)
                theirs = {f: study(f, gains) for f in have}
                study_best = (
                    max((f for f in theirs if theirs[f] is not None), key=lambda f: theirs[f])
                    if sum(t is not None for t in theirs.values()) >= 2
                    else "pushoff"
                )
                # push-off is the best where it is above each other family: decided by the ratios' ranges where a
                # figure is a lower bound ("no" as soon as one family is surely at or above it)
                low = lower_bounds(key, list(have))
                spans = [
                    _ratio_bounds(have["pushoff"], have[f], "pushoff" in low, f in low) for f in have if f != "pushoff"
                ]
                if not low:  # strictly above every other family: a tie (both 0, say) is not a lead
                    holds = "yes" if all(have["pushoff"] > v for f, v in have.items() if f != "pushoff") else "no"
                elif all(lo > 1.0 for lo, _ in spans):
                    holds = f"yes, with {', '.join(low)} a lower bound"
                elif any(hi <= 1.0 for _, hi in spans):
                    holds = f"no, with {', '.join(low)} a lower bound"
                else:
                    holds = _undecided(low)
                checks.append(
                    {
                        **row,
                        "quantity": f"best single family (of {len(have)})",
                        "ours": f"{best} (of lower bounds)" if low else best,
                        "study": study_best,
                        "holds?": holds,
                        "runs": runs(**{f: vals[f][1] for f in have}),
                    }
                )
                second = max((f for f in have if f != "pushoff"), key=have.get)
                pairs = [("foot_placement", "push-off / foot placement")] if "foot_placement" in have else []
                if second != "foot_placement":
                    pairs.append((second, f"push-off / the next best ({second})"))
                for other, what in pairs:
                    ratio = _div(have["pushoff"], have[other])
                    t_po, t_o = study("pushoff", gains), study(other, gains)
                    low = lower_bounds(key, ["pushoff", other])
                    lo, hi = _ratio_bounds(have["pushoff"], have[other], "pushoff" in low, other in low)
                    holds = (
                        _ranking_verdict(ratio, other)
                        if not low
                        else _bounded(lambda r: _ranking_verdict(r, other), lo, hi, low) or _undecided(low)
                    )
                    checks.append(
                        {
                            **row,
                            "quantity": what,
                            "ours": _bounded_text(ratio, lo, hi) if low else _ratio(ratio),
                            "study": "-" if (t_po is None or not t_o) else _ratio(t_po / t_o),
                            "holds?": holds,
                            "runs": runs(**{f: vals[f][1] for f in ("pushoff", other)}),
                        }
                    )
        checks += _correlation_checks({"model": model, "disturbance": dist, "setting": own}, families, censored)
        for scored in ("the design's pattern", "held-out patterns"):
            for family in sorted(
                per,
                key=lambda f: (
                    (SINGLE_FAMILIES + ("all_inputs",)).index(f) if f in SINGLE_FAMILIES + ("all_inputs",) else 99
                ),
            ):
                seed = "LQR" if value(family, ("LQR", scored))[0] is not None else "regression"
                (lqr, lv), (cma, cv) = value(family, (seed, scored)), value(family, ("CMA-ES", scored))
                if lqr is None or cma is None:
                    continue
                t_l, t_c = (study(family, "LQR"), study(family, "CMA-ES")) if seed == "LQR" else (None, None)
                paired = (
                    _paired_gain([w for w in families[family] if w["gains_from"] == "cmaes"])
                    if scored == "held-out patterns"
                    else None
                )
                cma_low, seed_low = (
                    bool(lower_bounds(("CMA-ES", scored), [family])),
                    bool(lower_bounds((seed, scored), [family])),
                )
                r = _div(cma, lqr)
                lo, hi = _ratio_bounds(cma, lqr, cma_low, seed_low)
                if not (cma_low or seed_low):
                    holds = _improvement_verdict(cma, lqr, paired, scale, unit)
                else:
                    # a lower bound decides where the ranges do: CMA-ES surely no higher than its seed is a "no"; surely
                    # higher on the one pattern a "yes" (held out, the paired test needs every pattern's figure)
                    which = ", ".join(n for n, c in ((f"{seed}'s", seed_low), ("CMA-ES's", cma_low)) if c)
                    holds = (
                        f"no, with {which} a lower bound"
                        if hi <= 1.0
                        else f"yes, with {which} a lower bound"
                        if lo > 1.0 and scored == "the design's pattern"
                        else _undecided([family])
                    )
                checks.append(
                    {
                        "model": model,
                        "disturbance": dist,
                        "setting": own,
                        "gains": f"CMA-ES / {seed}",
                        "scored on": scored,
                        "quantity": family,
                        "ours": _bounded_text(r, lo, hi) if (cma_low or seed_low) else _ratio(r),
                        "study": "-" if (t_l is None or t_c is None) else _ratio(t_c / t_l),
                        "holds?": holds,
                        "runs": runs(**{seed: lv, "CMA-ES": cv}),
                    }
                )
    return checks


def _energy_by_level(table):
    """The energy stage's bouts averaged per level, with the ankles' work summed (``work_ankles_J``)."""
    g = table.groupby("level").mean(numeric_only=True)
    g["work_ankles_J"] = g[[c for c in g.columns if c.startswith("work_") and "ankle" in c]].sum(axis=1, min_count=1)
    return g


def study_energy_rows(art, s) -> list[dict]:
    """Our energy stage beside the study's energy findings (``published.ENERGY``), for ground height at the
    normal speed: the largest change of the total work per step at the levels up to 1 % of the leg (any family,
    the study: negligible), and for push-off the speed, the steps without heel rise and the total, ankle and hip
    work at the largest level from 2 to 4 % of the leg against the undisturbed level (the study: 1.25 -> 1.54 m/s,
    0 -> over 90 %, +20 %, +60 %). Levels whose bouts all fell are left out; [] where the study gives nothing to
    compare or no level qualifies."""
    if s.disturbance.name != "ground_height" or variant(asdict(s.robot_params)) != "normal":
        return []
    g = _energy_by_level(art.table)
    g = g[np.isfinite(g["work_total_J"])]
    if g.empty or g["magnitude"].iloc[0] != 0.0:
        return []
    pct = 100.0 * g["magnitude"] / LEG_M
    base = g.iloc[0]
    rows = []
    small = g[(pct > 0) & (pct <= ENERGY["negligible_below_percent"] + 1e-9)]
    if not small.empty:
        change = (small["work_total_J"] - base["work_total_J"]) / base["work_total_J"]
        i = int(np.argmax(np.abs(change.to_numpy())))
        rows.append(
            {
                "finding": f"total work per step up to {ENERGY['negligible_below_percent']:g} % of the leg",
                "ours": f"{change.iloc[i]:+.1%} at {pct[small.index[i]]:.2f} % (the largest change there)",
                "study": "negligible (every family)",
            }
        )
    lo, hi = ENERGY["pushoff_band_percent"]
    band = g[(pct >= lo - 1e-9) & (pct <= hi + 1e-9)]
    if s.controller.name == "pushoff" and not band.empty:
        at, k = band.iloc[-1], band.index[-1]
        where = f"at {pct[k]:.2f} % of the leg"
        v0, v1 = ENERGY["speed_mps"]
        rows.append(
            {
                "finding": "speed",
                "ours": f"{base['speed_mps']:.3f} -> {at['speed_mps']:.3f} m/s {where}",
                "study": f"{v0:g} -> about {v1:g} m/s between {lo:g} and {hi:g} %",
            }
        )
        if np.isfinite(base["no_heel_rise"]) and np.isfinite(at["no_heel_rise"]):
            rows.append(
                {
                    "finding": "steps without heel rise",
                    "ours": f"{base['no_heel_rise']:.0%} -> {at['no_heel_rise']:.0%} {where}",
                    "study": f"{ENERGY['no_heel_rise'][0]:.0%} -> over {ENERGY['no_heel_rise'][1]:.0%}",
                }
            )
        parts = [
            ("total work per step", g["work_total_J"], f"about {ENERGY['total_work_change']:+.0%}"),
            ("ankle work per step", g["work_ankles_J"], f"about {ENERGY['ankle_work_change']:+.0%}"),
            ("hip work per step", g["work_hip_J"], "about none (the total's rise is all ankle work)"),
        ]
        for name, col, theirs in parts:
            rows.append(
                {
                    "finding": name,
                    "ours": f"{col[k] / col.iloc[0] - 1.0:+.1%} {where} ({col.iloc[0]:.1f} -> {col[k]:.1f} J)",
                    "study": theirs,
                }
            )
    return rows
