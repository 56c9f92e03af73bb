"""The linear model of a once-per-step law, by where the law decides its inputs (``controller.section``).

A law decided at one Poincare section has the step map's own linearization,
``x+ - x* = A (x - x*) + B (u - u*) + W w``, discrete LQR on it and the closed loop's multipliers
eig(A - B K). A study whose law decides its inputs at several sections registers a law of its own
in ``SECTION_LAWS`` under that section's name; every other section is ``SingleSection``.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from .design import lqr_gain
from .evaluation import floquet_multipliers
from .limit_cycle import Linearization, linearize
from .registry import SECTION_LAWS
from .store import Artifact


class SectionLaw(Protocol):
    """What the linearize and design stages need of a law's sections."""

    def linearize(
        self, step_map, x_star, u_full, input_index, h: float, input_scale
    ) -> tuple[Linearization, list[tuple[str, np.ndarray, list, list]]]:
        """The whole step's linear model, and further matrices (name, M, row names, column names) to store."""

    def gain(self, robot, input_index, lin: Artifact, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
        """The LQR gain K (controller inputs x section states) for the diagonal weights Q, R."""

    def multipliers(self, robot, input_index, lin: Artifact, K: np.ndarray) -> np.ndarray:
        """The closed loop u = u* - K (x - x*)'s Floquet multipliers, largest modulus first."""

    def mask(self, robot, input_index) -> np.ndarray | None:
        """K's entries the law's structure allows (None: all)."""


class SingleSection:
    """Every input decided at one section: the step map's linearization, DARE LQR, eig(A - B K)."""

    def linearize(self, step_map, x_star, u_full, input_index, h, input_scale):
        return linearize(step_map, x_star, u_full, input_index, h, input_scale), []

    def gain(self, robot, input_index, lin, Q, R):
        return lqr_gain(lin.matrix("A"), lin.matrix("B"), np.diag(Q), np.diag(R))

    def multipliers(self, robot, input_index, lin, K):
        return floquet_multipliers(lin.matrix("A"), lin.matrix("B"), K)

    def mask(self, robot, input_index):
        return None


SINGLE_SECTION = SingleSection()


def section_law(section: str) -> Any:
    """The law registered for ``section``, else ``SINGLE_SECTION``."""
    return SECTION_LAWS[section] if section in SECTION_LAWS else SINGLE_SECTION
