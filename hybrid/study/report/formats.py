"""How the report writes numbers: iterations in thousands, quartiles, p-values."""

from __future__ import annotations

import math

import numpy as np


def quartiles(values) -> tuple[float, float, float] | None:
    if len(values) == 0:
        return None
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return float(median), float(q1), float(q3)


def kilo(value: float | None) -> str:
    return (
        "—" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value / 1000:.2f}K"
    )


def quartiles_text(q: tuple[float, float, float] | None) -> str:
    return "—" if q is None else f"{q[0] / 1000:.2f}K [{q[1] / 1000:.2f}–{q[2] / 1000:.2f}]"


def iqr_text(values) -> str:
    return quartiles_text(quartiles(values))


def p_text(p: float) -> str:
    return "p<.001" if p < 0.001 else f"p={p:.3f}"
