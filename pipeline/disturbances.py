"""Seeded disturbance patterns: a unit pattern drawn once per bout, scaled by the magnitude."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .registry import DISTURBANCES


@dataclass(frozen=True)
class GroundHeight:
    """Flat patches under each landing foot, heights uniform in [-m/2, m/2] (m = range, in m).

    The walker starts on a patch at height 0; the step-map channel is the landing patch's
    height relative to the stance patch, ``h[k] - h[k-1]``.
    """

    name: str = "ground_height"
    channel: str = "ground_height"
    unit: str = "m"
    random: bool = True  # patterns differ by index (a held-out pattern is a new draw)

    def unit_pattern(self, seed: int, pattern: int, n_steps: int) -> np.ndarray:
        # PCG64 from a fixed seed sequence: the same numbers on every machine and engine.
        rng = np.random.default_rng([seed, pattern])
        return rng.uniform(-0.5, 0.5, size=n_steps)

    def sequence(self, unit_pattern: np.ndarray, magnitude: float) -> np.ndarray:
        heights = magnitude * unit_pattern
        return np.diff(np.concatenate([[0.0], heights]))


DISTURBANCES.add("ground_height")(GroundHeight())


@dataclass(frozen=True)
class LateralImpulse:
    """An impulse on the pelvis along its lateral axis at each heel strike, uniform in [-m, m] (m in N s).

    The step map's channel is the impulse of that step's strike (a robot may read it in the frame of the step's
    stance leg, so that its sign alternates with the leg in the world; the draw is symmetric).
    """

    name: str = "lateral_impulse"
    channel: str = "lateral_impulse"
    unit: str = "N s"
    random: bool = True

    def unit_pattern(self, seed: int, pattern: int, n_steps: int) -> np.ndarray:
        rng = np.random.default_rng([seed, pattern, 1])  # 1: a stream apart from ground_height's
        return rng.uniform(-1.0, 1.0, size=n_steps)

    def sequence(self, unit_pattern: np.ndarray, magnitude: float) -> np.ndarray:
        return magnitude * unit_pattern


DISTURBANCES.add("lateral_impulse")(LateralImpulse())


@dataclass(frozen=True)
class Probe:
    """A deterministic probe (no random pattern): the channel's value per step is magnitude m times
    ``profile`` (repeated to the bout's length when ``repeat``, else zero after it). Its tolerance is the
    largest m survived for n_steps, as for the random disturbances.

    step_down: one step down of m at the first footfall (the ground stays there);
    step_up: one step up of m at the first footfall (the ground stays there);
    steps_down: every footfall m lower than the last (a staircase, an approximate downhill slope);
    single_impulse: one lateral impulse of m on the first step, none after.
    """

    name: str
    channel: str
    unit: str
    profile: tuple[float, ...]
    repeat: bool = False
    random: bool = False  # every pattern is the same profile

    def unit_pattern(self, seed: int, pattern: int, n_steps: int) -> np.ndarray:
        if self.repeat:
            return np.resize(np.asarray(self.profile, float), n_steps)
        out = np.zeros(n_steps)
        out[: len(self.profile)] = self.profile[:n_steps]
        return out

    def sequence(self, unit_pattern: np.ndarray, magnitude: float) -> np.ndarray:
        return magnitude * unit_pattern


DISTURBANCES.add("step_down")(Probe("step_down", "ground_height", "m", (-1.0,)))
DISTURBANCES.add("step_up")(Probe("step_up", "ground_height", "m", (1.0,)))
DISTURBANCES.add("steps_down")(Probe("steps_down", "ground_height", "m", (-1.0,), repeat=True))
DISTURBANCES.add("single_impulse")(Probe("single_impulse", "lateral_impulse", "N s", (1.0,)))


def disturbance_matrix(
    disturbance, channels: tuple[str, ...], unit_pattern: np.ndarray, magnitude: float
) -> np.ndarray:
    """Per-step disturbance vectors (n_steps x len(channels)) for the step map."""
    w = np.zeros((len(unit_pattern), len(channels)))
    w[:, channels.index(disturbance.channel)] = disturbance.sequence(unit_pattern, magnitude)
    return w
