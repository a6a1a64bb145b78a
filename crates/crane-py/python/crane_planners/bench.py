"""The harness from Python: registered planners and a Python policy on the same targets."""

from __future__ import annotations

import csv
import io
import os
from typing import Any, Callable, Sequence

import numpy as np

from . import _native

Policy = Callable[[np.ndarray], Sequence[float]]


def _parse(text: str) -> list[dict[str, Any]]:
    rows = []
    for row in csv.DictReader(io.StringIO(text)):
        out: dict[str, Any] = {}
        for k, v in row.items():
            try:
                out[k] = int(v)
            except ValueError:
                try:
                    out[k] = float(v)
                except ValueError:
                    out[k] = v
        rows.append(out)
    return rows


class BenchResult:
    """What ``bench`` returns: ``episodes`` and ``summary`` as lists of dicts (the
    columns of ``episodes.csv`` and ``summary.csv``), their CSV text, and
    ``to_pandas()`` where pandas is installed."""

    def __init__(self, episodes_csv: str, summary_csv: str) -> None:
        self.episodes_csv = episodes_csv
        self.summary_csv = summary_csv
        self.episodes = _parse(episodes_csv)
        self.summary = _parse(summary_csv)

    def to_pandas(self):
        """``(episodes, summary)`` as pandas DataFrames."""
        import pandas as pd

        return pd.read_csv(io.StringIO(self.episodes_csv)), pd.read_csv(
            io.StringIO(self.summary_csv)
        )

    def __repr__(self) -> str:
        cells = ", ".join(
            f"{r['planner']}: {r['success_rate']:.2f}" for r in self.summary
        )
        return f"BenchResult({len(self.episodes)} episodes; success {cells})"


def bench(
    scenario: str,
    planners: Sequence[str] | None = None,
    policy: Policy | None = None,
    *,
    policy_name: str = "python",
    layout: str = "paper",
    episodes: int | None = None,
    seed: int | None = None,
    threads: int | None = None,
    criterion: str = "set-down",
    overrides: Sequence[str] | None = None,
    out: str | os.PathLike | None = None,
) -> BenchResult:
    """Runs registered ``planners`` (names as ``bench-planners --planners``; a PPO
    model's name, ``ppo-model1``, stands for all its training seeds) and ``policy`` (a
    callable from the observation vector in ``layout`` to 3 boom-tip increments in m;
    an object with a ``reset()`` method has it called before each episode) on the same
    ``episodes`` seeded targets of ``scenario`` (defaults: the scenario's episodes and
    seed), with the harness's metrics. ``criterion`` is ``"set-down"`` (reached, then
    lowered onto the support and at rest there), ``"place"`` (the hover ending: reached,
    then placed in the air) or ``"reach"`` (the paper's; the lift ends with a
    set-down), as ``bench-planners --success``. With ``out``, writes ``episodes.csv`` and
    ``summary.csv`` there as ``bench-planners`` does.
    """
    ep, su = _native.bench(
        str(scenario),
        list(planners) if planners else None,
        policy,
        policy_name,
        layout,
        episodes,
        seed,
        threads,
        criterion,
        list(overrides or []),
        None if out is None else os.fspath(out),
    )
    return BenchResult(ep, su)


def planner_actions(
    scenario: str,
    planner: str,
    episode: int = 0,
    seed: int | None = None,
    overrides: Sequence[str] | None = None,
) -> tuple[np.ndarray, str]:
    """The boom-tip increments (``(steps, 3)``, m) that registered ``planner``'s
    controller commanded in ``episode`` of ``scenario``, and the episode's outcome."""
    actions, outcome = _native.planner_actions(
        str(scenario), planner, episode, seed, list(overrides or [])
    )
    return np.asarray(actions, dtype=np.float64).reshape(-1, 3), outcome
