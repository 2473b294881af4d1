"""Whether tuning settled: each study's best-so-far curve, the not-converged rule, the spread across tuning seeds.

A study's best so far after trial n is the lowest training objective of its complete trials up to n
(a pruned trial's objective covers only the tasks it ran, so it is not compared). A study is *not
converged* (:func:`converged`) where its last quarter of trials still lowered the best by more than
:data:`IMPROVEMENT` (5 %): more trials would likely have found better gains. Tuning's own spread
is the tuned test score (the geometric mean of the ratios to the reference over the robot's test
tasks) of each study's pick, across the tuning seeds (:func:`spread`).

The report's tuning section (:func:`render_tuning`) and its figure (:func:`plot_best_so_far`,
matplotlib imported there only) are drawn from ``results.json``.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from elbowsat.benchmark.objective import geometric_mean

if TYPE_CHECKING:
    from elbowsat.benchmark.adoption import Adoption
    from elbowsat.benchmark.scoring import TaskScore
    from elbowsat.benchmark.tuning import Study

__all__ = [
    "IMPROVEMENT",
    "best_so_far",
    "converged",
    "plot_best_so_far",
    "render_tuning",
    "save_best_so_far",
    "spread",
    "study_summary",
    "tuning_entry",
]

#: The relative improvement of the best in the last quarter of the trials above which a study is not converged.
IMPROVEMENT = 0.05
#: The share of the trials, at the end, whose improvement :func:`converged` weighs.
LAST_SHARE = 0.25


def best_so_far(values: Sequence[float], pruned: Sequence[bool]) -> list[float | None]:
    """The lowest objective of the complete trials up to each trial (None before the first complete one).

    Args:
        values: Each trial's objective in rad, in trial order.
        pruned: Whether each trial was pruned.
    """
    out: list[float | None] = []
    best = math.inf
    for value, cut in zip(values, pruned, strict=True):
        if not cut and math.isfinite(value):
            best = min(best, value)
        out.append(best if math.isfinite(best) else None)
    return out


def last_improvement(best: Sequence[float | None]) -> float | None:
    """How much the last quarter of the trials lowered the best, relative to the best before it.

    None when no trial before the last quarter is complete (or there is no trial before it).
    """
    n = len(best)
    last = math.ceil(LAST_SHARE * n)
    if n - last < 1:
        return None
    before, after = best[n - last - 1], best[-1]
    if before is None or after is None:
        return None
    return (before - after) / before


def converged(best: Sequence[float | None]) -> bool:
    """Whether a study's best-so-far curve settled: its last quarter improved the best by at most 5 %.

    A study with no complete trial before its last quarter (one of a single trial, say) is not converged.
    """
    improvement = last_improvement(best)
    return improvement is not None and improvement <= IMPROVEMENT


def study_summary(values: Sequence[float], pruned: Sequence[bool]) -> dict[str, Any]:
    """One study's curve, its last quarter's improvement, whether it converged, and its pruned trials."""
    best = best_so_far(values, pruned)
    return {
        "best_so_far": best,
        "improvement": last_improvement(best),
        "converged": converged(best),
        "pruned": sum(bool(p) for p in pruned),
    }


def spread(scores: Sequence[float]) -> dict[str, float | None]:
    """The minimum, median and maximum of the tuned test scores across tuning seeds (None for none)."""
    if not scores:
        return {"min": None, "median": None, "max": None}
    return {"min": min(scores), "median": float(statistics.median(scores)), "max": max(scores)}


def tuning_entry(choice: Adoption, studies: Sequence[Study], by_seed: Sequence[TaskScore]) -> dict[str, Any]:
    """One controller's entry of ``tuning`` in ``results.json``: the preferred pick, adoption, studies, spread.

    Args:
        choice: What validation chose.
        studies: The controller's studies, one per tuning seed.
        by_seed: The test scores with one variant ``seed-S`` per tuning seed (each seed's pick).

    Returns:
        ``number``, ``value``, ``params``, ``gains`` and ``values`` of the preferred study's pick (the
        tuned candidate that met the defaults on validation; None and empty without one), ``adopted``,
        ``seed``, ``validation`` (:meth:`Adoption.to_dict`), ``studies`` (each with its curve and
        whether it converged), ``test_by_seed`` (each pick's test geometric mean × ref) and ``spread``.
    """
    preferred = next((s for s in studies if s.tuning_seed == choice.preferred), None)
    pick = None if choice.preferred is None else choice.picks[choice.preferred]
    test = {}
    for seed in choice.picks:
        label = f"seed-{seed}/{choice.controller}"
        ratios = [s.ratios[label] for s in by_seed if label in s.ratios]
        if ratios:
            test[str(seed)] = geometric_mean(ratios)
    return {
        "number": None if pick is None else pick.trial,
        "value": None if pick is None else pick.training,
        "params": {} if pick is None or preferred is None or pick.trial is None else preferred.params[pick.trial],
        "gains": {} if pick is None else pick.gains,
        "values": [] if preferred is None else preferred.values,
        "adopted": choice.adopted,
        "seed": choice.preferred,
        "validation": choice.to_dict(),
        "studies": [{"seed": s.tuning_seed, **s.to_dict(), **study_summary(s.values, s.pruned)} for s in studies],
        "test_by_seed": test,
        "spread": spread(list(test.values())),
    }


def _g(value: Any) -> str:
    return "–" if value is None else f"{value:.3g}"


def render_tuning(entry: Mapping[str, Any]) -> list[str]:
    """The Markdown of one robot's tuning: adoption on validation, convergence, and the spread across seeds.

    Args:
        entry: The robot's entry of ``results.json``.
    """
    tuning = entry.get("tuning", {})
    if not tuning:
        return []
    lines = [
        "",
        f"Validation ({entry['tasks'].get('validation', 0)} tasks) chose between each controller's defaults and"
        " its best trials; test scores across tuning seeds are the geometric mean × ref of each seed's pick:",
        "",
        "| controller | adopted | validation: defaults | validation: tuned | studies | test × ref across seeds"
        " (min / median / max) |",
        "|---|---|---|---|---|---|",
    ]
    for name, best in tuning.items():
        choice = best["validation"]
        defaults = choice["candidates"][0]["validation"]
        pick = next(
            (c for c in choice["candidates"] if c["seed"] == choice["seed"] and c["trial"] == best["number"]), None
        )
        adopted = "yes" if choice["adopted"] else "**not adopted**: the defaults won on validation"
        if choice["seed"] is not None and len(best["studies"]) > 1:
            adopted += f" (seed {choice['seed']})" if choice["adopted"] else ""
        studies = "; ".join(
            f"seed {s['seed']}: {'converged' if s['converged'] else '**not converged**'}"
            f" (last quarter: {_percent(s['improvement'])}; {s['pruned']} of {len(s['best_so_far'])} trials pruned)"
            for s in best["studies"]
        )
        spread_ = best["spread"]
        lines.append(
            f"| {name} | {adopted} | {_g(defaults)} | {_g(None if pick is None else pick['validation'])} | {studies} |"
            f" {_g(spread_['min'])} / {_g(spread_['median'])} / {_g(spread_['max'])} |"
        )
    not_adopted = [name for name, best in tuning.items() if not best["validation"]["adopted"]]
    if not_adopted:
        lines += ["", f"Not adopted (their tuned variant is the defaults): {', '.join(not_adopted)}."]
    open_ = [name for name, best in tuning.items() if not all(s["converged"] for s in best["studies"])]
    if open_:
        lines += [
            "",
            f"Not converged (the last quarter of the trials still improved the best by more than"
            f" {IMPROVEMENT:.0%}): {', '.join(open_)}.",
        ]
    return lines


def _percent(value: float | None) -> str:
    """The last quarter's improvement of the best, in words."""
    if value is None:
        return "no complete trial before it"
    return f"best −{value:.1%}" if value > 0 else "no improvement"


def plot_best_so_far(entry: Mapping[str, Any], *, title: str = "", axes: Any = None) -> tuple[Any, Any]:
    """Each study's best-so-far training objective against the trial number (log scale).

    Args:
        entry: The robot's entry of ``results.json``.
        title: The axes' title.
        axes: Matplotlib axes to draw into (default: a new figure).
    """
    if axes is None:
        from matplotlib.figure import Figure

        figure = Figure(figsize=(6.4, 4.0), layout="constrained")
        axes = figure.add_subplot()
    figure = axes.figure
    for name, best in entry.get("tuning", {}).items():
        for study in best["studies"]:
            curve = study["best_so_far"]
            trials = [n for n, v in enumerate(curve) if v is not None]
            label = name if len(best["studies"]) == 1 else f"{name} (seed {study['seed']})"
            axes.step(trials, [curve[n] for n in trials], where="post", label=label)
    axes.set_yscale("log")
    axes.set_xlabel("trial")
    axes.set_ylabel("best training objective so far (rad)")
    axes.set_title(title)
    if axes.get_legend_handles_labels()[0]:
        axes.legend(fontsize="small")
    return figure, axes


def save_best_so_far(entry: Mapping[str, Any], robot: str, directory: Path, figures: str) -> list[str]:
    """Draw the robot's best-so-far figure into ``directory/figures``; its name relative to ``directory`` (if any)."""
    if not entry.get("tuning"):
        return []
    from elbowsat.viz.benchmark import save_figure

    figure, _ = plot_best_so_far(entry, title=f"{robot}: tuning, best so far")
    name = f"{figures}/{entry['key']}_best_so_far.png"
    save_figure(figure, directory / name)
    return [name]
