"""The report's tables: the paper's Tables 4 and 5 and ANOVA as printed, ours by reward x estimate
x memory, by task and by configuration, and the CPUs the runs were trained on."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

from hybrid.study.report.formats import quartiles

# The paper's Table 5 (Zamani et al. 2018): success %, learning iterations x1K (mean ± SE), 160 runs each.
PAPER_TABLE5 = {
    ("ir", "global", "per"): (90.63, 3.09, 36.15, 6.85),
    ("ir", "global", "uer"): (83.13, 5.60, 47.28, 7.90),
    ("ir", "local", "per"): (90.00, 3.16, 39.57, 7.24),
    ("ir", "local", "uer"): (92.50, 3.23, 43.21, 8.26),
    ("otr", "global", "per"): (86.25, 3.64, 50.95, 10.14),
    ("otr", "global", "uer"): (57.50, 7.50, 66.60, 10.66),
    ("otr", "local", "per"): (85.63, 4.74, 56.86, 10.06),
    ("otr", "local", "uer"): (56.25, 8.21, 66.62, 10.30),
}


# Table 4: the fastest agent with 100 % success, and the three largest factor combinations with it.
PAPER_TABLE4 = [
    ("IR", "UER", "local", "DRL2", "trainable", "1.00", "10.73K ± 5.12K"),
    ("IR/OTR", "PER", "local", "DRL1", "trainable", "1.00", "22.69K ± 5.56K"),
    ("OTR", "PER", "local", "DRL2", "target/trainable", "1.00", "53.57K ± 23.98K"),
    ("IR", "PER/UER", "global", "DRL3", "target", "1.00", "61.39K ± 6.23K"),
]


PAPER_ANOVA = {
    "success": "reward F=36.38 p<.001 ηp²=.36; memory F=29.06 p<.001 ηp²=.31; source F=14.36 p<.001 "
    "ηp²=.18; net F=3.70 p<.05 ηp²=.15; estimate F=.35 p=.559 ηp²=.01",
    "speed": "reward F=73.24 p<.001 ηp²=.54; memory F=23.74 p<.001 ηp²=.28; estimate F=765.61 p<.001 "
    "ηp²=.93 (as printed); source F=.64 p=.428; net F=.93 p=.43",
}


def table5(frame, factors: list[str]) -> list[dict]:
    if not {"reward", "estimate", "memory"} <= set(factors):
        return []
    out = []
    for (reward, estimate, memory), group in frame.groupby(["reward", "estimate", "memory"], sort=True):
        speeds = group["speed"].dropna()
        p = group["success"].mean()
        out.append(
            {
                "approach": f"{reward.upper()} + {'G' if estimate == 'global' else 'L'} + {memory.upper()}",
                "runs": len(group),
                "success_pct": 100 * p,
                "success_se": 100 * math.sqrt(p * (1 - p) / len(group)),
                "speed_mean": float(speeds.mean()) if len(speeds) else None,
                "speed_se": float(speeds.std(ddof=1) / math.sqrt(len(speeds))) if len(speeds) > 1 else None,
                "speed_quartiles": quartiles(speeds.to_numpy()),
                "paper": PAPER_TABLE5.get((reward, estimate, memory)),
            }
        )
    return out


def summary(group) -> dict:
    """A group of runs: how many, the success rate and the learning speed (mean, std, quartiles)."""
    speeds = group["speed"].dropna()
    return {
        "runs": len(group),
        "success_rate": float(group["success"].mean()),
        "speed_mean": float(speeds.mean()) if len(speeds) else None,
        "speed_std": float(speeds.std(ddof=1)) if len(speeds) > 1 else None,
        "speed_quartiles": quartiles(speeds.to_numpy()),
    }


def by_task(frame, cap: int) -> list[dict]:
    """Each task's runs: success, reached the goal, at the cap, the learning speed
    (the paper's tables pool the two tasks; a task nobody learns hides in the pool)."""
    return [
        {
            "task": task,
            **summary(group),
            "reached_rate": float(group["reached"].mean()),
            "at_cap": int((group["iterations"] >= cap).sum()),
            "agent_iterations": int(group["iterations"].sum()),
        }
        for task, group in frame.groupby("task", sort=False)
    ]


def configurations(frame, factors: list[str]) -> list[dict]:
    out = [
        {"configuration": label, **{f: group[f].iloc[0] for f in factors}, **summary(group)}
        for label, group in frame.groupby("label", sort=False)
    ]
    out.sort(key=lambda c: (-c["success_rate"], c["speed_mean"] if c["speed_mean"] is not None else math.inf))
    return out


def trained_on(rows: Sequence[dict]) -> list[dict]:
    """The CPUs the runs were trained on, as their rows' ``worker`` names them (``host:pid (CPU)``;
    rows stored before the CPU was recorded count as None), most runs first."""
    counts: dict[str | None, int] = {}
    for row in rows:
        match = re.search(r"\((.+)\)\s*$", row.get("worker") or "")
        cpu = match.group(1) if match else None
        counts[cpu] = counts.get(cpu, 0) + 1
    return [{"cpu": cpu, "runs": n} for cpu, n in sorted(counts.items(), key=lambda item: -item[1])]
