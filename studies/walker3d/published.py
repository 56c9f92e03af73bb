"""The published figures of Kim & Collins' 3-D walker study (``docs/studies/walker3d.md``, section 7)
that our walker3d runs are compared with, keyed by what a run's config selects."""

from __future__ import annotations

# The study's "% leg length" is of the leg from hip to sole, 1.09 m (spec section 1: 7.8 % = 0.085 m,
# 1.5 % = 0.016 m): ground height h (m) is 100 h / LEG_M % leg.
LEG_M = 1.09


def percent_of_leg(h_m: float) -> float:
    return 100.0 * h_m / LEG_M


# maximum tolerable random ground-height disturbance, % leg length (of LEG_M)
GROUND_HEIGHT = {  # variant -> family -> (LQR, CMA-ES)
    "normal": {
        "step_width": (0.96, 1.10),
        "foot_placement": (1.50, 1.50),
        "ankle_roll": (0.12, 0.78),
        "pushoff": (2.94, 7.80),
        "all_inputs": (3.21, 7.98),
        # the reduced-order push-off, the study's one-gain law on the eversion rate: after CMA-ES only (its
        # regression's figure is not given; its RMS error about 19.5 %, REDUCED_RMS_ERROR)
        "pushoff_reduced": (None, 1.8),
    },
    "spring_hip": {
        "step_width": (0.04, 0.13),
        "foot_placement": (0.04, 0.13),
        "ankle_roll": (0.17, 0.28),
        "pushoff": (0.41, 0.66),
        "all_inputs": (0.44, 0.81),
    },
    "wide": {"pushoff": (4.3, None)},
}
# random lateral impulse, N s (CMA-ES only, "about")
LATERAL_IMPULSE = {"normal": {"pushoff": (None, 6.3), "foot_placement": (None, 2.6)}}
# largest Floquet multiplier and gait sensitivity norm with the LQR gains (normal speed)
FLOQUET_GSN_LQR = {
    "step_width": (0.513, 0.093),
    "foot_placement": (0.381, 0.073),
    "ankle_roll": (0.533, 0.114),
    "pushoff": (0.533, 0.235),
    "all_inputs": (0.532, 0.308),
}
# positive work per step (J) with push-off control (LQR) under random ground height of 2.9 % of the leg, by model (spec
# section 7: "at 2.9 % disturbance they used 188.8 and 182.8 J per step", after "wider steps: 4.3 % vs 2.9 % at 0.15 m";
# we read the two in that sentence's order, wide steps first)
REDUCED_RMS_ERROR = 0.195  # the reduced-order law's regression on the full-state push-off law, RMS error / command
PUSHOFF_WORK_AT = {"percent": 2.9, "normal": 182.8, "wide": 188.8}
# the energy findings under random ground height at the normal speed (spec section 7, the study's Fig. 7): no
# noticeable change below 1 % of the leg for any family; with push-off control between about 2 and 4 % the speed rose
# from 1.25 to about 1.54 m/s, the steps without heel rise from 0 to over 90 %, the total work by about 20 %, all of it
# ankle work (+60 %)
ENERGY = {
    "negligible_below_percent": 1.0,
    "pushoff_band_percent": (2.0, 4.0),
    "speed_mps": (1.25, 1.54),
    "no_heel_rise": (0.0, 0.90),
    "total_work_change": 0.20,
    "ankle_work_change": 0.60,
}
FAMILIES = ("step_width", "foot_placement", "ankle_roll", "pushoff", "all_inputs")


def variant(robot_params) -> str:
    """Which of the study's models a walker3d config is: normal, slow, wide or spring_hip."""
    if robot_params["hip_kp"] < 100.0:
        return "spring_hip"
    if abs(robot_params["target_step_width"] - 0.20) < 1e-9:
        return "wide"
    return "slow" if robot_params["gait"] == "slow" else "normal"


def published(family: str, disturbance: str, design: str, which: str) -> float | None:
    """The study's tolerance for this family, disturbance, design (lqr / cmaes) and variant, in our units
    (m of ground height, N s of impulse), or None where it gives none."""
    table = {"ground_height": GROUND_HEIGHT, "lateral_impulse": LATERAL_IMPULSE}.get(disturbance, {})  # probes: none
    pair = table.get(which, {}).get(family)
    if pair is None:
        return None
    value = pair[0 if design == "lqr" else 1]
    if value is None:
        return None
    return value / 100.0 * LEG_M if disturbance == "ground_height" else value
