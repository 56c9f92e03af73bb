"""The published figures of Griffin & Grizzle's robust gait study (docs/studies/planar_biped.md, section 5)
that our planar biped's gaits are compared with."""

from __future__ import annotations

GAIT_NAMES = {"none": "Nominal", "unscaled": "NS_4cm", "scaled": "S_4cm"}
GIVEN = "starting gait (not optimized)"  # design=hzd_given: the study has no such row


def gait_name(summary: dict) -> str:
    """The study's name of a gait design's result (its robust variant), or GIVEN for design=hzd_given."""
    if not summary.get("optimized", True):
        return GIVEN
    return GAIT_NAMES.get(summary["robust"], summary["robust"])


STUDY_STEPS = {  # (terrain, gait) -> mean, median, min, max, coefficient of variation, finished (of 50)
    ("step", "Nominal"): (192, 112, 6, 1157, 1.22, 0),
    ("step", "NS_4cm"): (85, 67, 5, 404, 0.96, 0),
    ("step", "S_4cm"): (4616, 4499, 165, 10000, 0.73, 4),
    ("sloped", "Nominal"): (481, 331, 17, 2224, 0.93, 0),
    ("sloped", "NS_4cm"): (218, 178, 15, 740, 0.79, 0),
    ("sloped", "S_4cm"): (4543, 3335, 40, 10000, 0.71, 8),
}
STUDY_EFFICIENCY = {  # step change (m) -> J0 (J/m) per gait; None = unstable
    0.03: {"Nominal": None, "NS_4cm": None, "S_4cm": 58.5},
    0.02: {"Nominal": 41.2, "NS_4cm": 42.4, "S_4cm": 55.7},
    0.0: {"Nominal": 35.6, "NS_4cm": 39.6, "S_4cm": 52.5},
    -0.02: {"Nominal": 35.2, "NS_4cm": 37.8, "S_4cm": 48.4},
    -0.04: {"Nominal": 42.3, "NS_4cm": 36.0, "S_4cm": 39.7},
}
STAT_KEYS = ("mean", "median", "min", "max", "coefficient_of_variation", "finished")
