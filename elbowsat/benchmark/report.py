"""The benchmark's report: ``DIR/report.md`` from ``results.json``, with its figures.

The page is written from the results alone (plain data); the figures, one performance profile per
robot and regime and tuned against defaults, come from :mod:`elbowsat.viz.benchmark`. Every figure
on the page is a number of the results, none is typed in. It opens with what the statistics can
show (:func:`caveats`: the tasks per cell, the smallest p the test can give there, the bootstrap's
resolution, the tuning's own spread, what *level* means), and each cell says its decision
(:mod:`~elbowsat.benchmark.decision`): a winner, or the controllers that are level.
docs/make_benchmark.py renders docs/benchmark.md with the same :func:`render_report`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from elbowsat._io import atomic_write
from elbowsat.benchmark.convergence import render_tuning, save_best_so_far
from elbowsat.benchmark.objective import NOT_SETTLED_FACTOR, PENALTY
from elbowsat.benchmark.stats import CONFIDENCE

__all__ = ["REPORT_FILE", "caveats", "headline", "render_report", "save_figures", "verdict", "write_report"]

REPORT_FILE = "report.md"
FIGURES_DIR = "figures"


def _g(value: Any) -> str:
    return "–" if value is None else f"{value:.3g}"


def _interval(gm: Mapping[str, Any]) -> str:
    if gm["low"] is None:
        return f"{_g(gm['value'])} (n = {gm['n']}, no interval)"
    return f"{_g(gm['value'])} [{_g(gm['low'])}, {_g(gm['high'])}]"


def save_figures(results: Mapping[str, Any], directory: Path) -> dict[str, list[str]]:
    """Draw each robot's figures into ``directory/figures``; robot → the files, relative to ``directory``."""
    from elbowsat.viz.benchmark import plot_performance_profile, plot_tuned_vs_defaults, save_figure

    out: dict[str, list[str]] = {}
    for robot, entry in results["robots"].items():
        key = entry["key"]
        files = []
        labels = [
            f"{'tuned' if name in results['tuned'] else 'defaults'}/{name}" for name in results["scored_controllers"]
        ]
        for regime in ("all", "binding", "free"):
            if not entry["summary"][regime]["tasks"]:
                continue
            title = f"Performance profile, {robot}: {regime} tasks"
            figure, _ = plot_performance_profile(entry["scores"], labels, regime=regime, title=title)
            name = f"{FIGURES_DIR}/{key}_profile_{regime}.png"
            save_figure(figure, directory / name)
            files.append(name)
        if results["tuned"]:
            figure, _ = plot_tuned_vs_defaults(entry["scores"], results["tuned"], title=f"{robot}: tuned vs defaults")
            name = f"{FIGURES_DIR}/{key}_tuned_vs_defaults.png"
            save_figure(figure, directory / name)
            files.append(name)
        files += save_best_so_far(entry, robot, directory, FIGURES_DIR)
        out[robot] = files
    return out


def _table(summary: Mapping[str, Any], to_oracle: bool) -> list[str]:
    """The cell's table; ``to_oracle`` adds the geometric mean over the oracle's RMS."""
    extra = " geometric mean × oracle [95 % CI] |" if to_oracle else ""
    lines = [
        "| controller | gains | geometric mean × ref [95 % CI] | IQM × ref [95 % CI] |" + extra + " median | p90 |"
        " worst | settled | past a bound | failed | compute / rnea |",
        "|---|---|---|---|" + ("---|" if to_oracle else "") + "---|---|---|---|---|---|---|",
    ]
    for name, variants in summary["controllers"].items():
        for variant, s in variants.items():
            oracle = s.get("oracle_geometric_mean")
            cell = f" {'–' if oracle is None else _interval(oracle)} |" if to_oracle else ""
            lines.append(
                f"| {name} | {variant} | {_interval(s['geometric_mean'])} | {_interval(s['iqm'])} |{cell}"
                f" {_g(s['median'])} | {_g(s['p90'])} | {_g(s['worst'])} | {s['settle_rate']:.0%} |"
                f" {s['violations']} | {s['failed']} | {_g(s['compute_per_sample_rnea'])} |"
            )
    return lines


def verdict(summary: Mapping[str, Any]) -> str:
    """The cell's decision in a few words: ``winner: X``, ``level: A, B, C``, or ``–``."""
    decision = summary.get("decision")
    if decision is None:
        return "–"
    if decision["winner"] is not None:
        return f"winner: {decision['winner']}"
    return "level: " + ", ".join(decision["level"])


def _decision(summary: Mapping[str, Any]) -> list[str]:
    decision = summary.get("decision")
    if decision is None or not decision["steps"]:
        return []
    steps = "; ".join(
        f"{s['against']}: ratio {_g(s['ratio'])}, p {_g(s['p_value'])} (Holm {_g(s['holm_p'])}) at α"
        f" {_g(s['level'])}, interval [{_g(s['low'])}, {_g(s['high'])}]"
        f" → {'shown worse' if s['shown_worse'] else 'not shown worse'}"
        for s in decision["steps"]
    )
    if decision["winner"] is not None:
        head = f"**Winner: {decision['winner']}**, shown better than every other buildable controller."
    else:
        head = (
            f"**Level: {', '.join(decision['level'])}**: the lowest geometric mean, {decision['best']}, is not shown"
            " better than the others named."
        )
    return [f"{head} Holm's steps, {decision['best']} against each (its ratio over the other's): {steps}.", ""]


def _pairs(summary: Mapping[str, Any]) -> list[str]:
    names = list(summary.get("pairs", {}))
    if len(names) < 2:
        return []
    lines = [
        "Each buildable controller (row) against each other (column) on the same tasks, each at its best variant:"
        " the paired geometric-mean ratio row / column [95 % CI], the probability of improvement P(row < column)"
        " (a tie counts half) [95 % CI], and the paired Wilcoxon p:",
        "",
        "| | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for a in names:
        cells = []
        for b in names:
            w = summary["pairs"][a].get(b)
            cells.append(
                ""
                if w is None
                else f"{_g(w['ratio'])} [{_g(w['ratio_low'])}, {_g(w['ratio_high'])}];"
                f" {_pct(w['improvement'])} [{_pct(w['improvement_low'])}, {_pct(w['improvement_high'])}];"
                f" p {_g(w['p_value'])}"
            )
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    return lines


def _pct(value: Any) -> str:
    return "–" if value is None else f"{value:.0%}"


def _best_variant(results: Mapping[str, Any], name: str) -> str:
    return "tuned" if name in results["tuned"] else "defaults"


def headline(results: Mapping[str, Any]) -> list[str]:
    """One table: per robot and regime, each buildable controller's geometric mean × ref at its best variant.

    A controller's best variant is ``tuned`` where it was tuned. A cell's winner is in bold, and the
    last column is the cell's decision (:mod:`~elbowsat.benchmark.decision`); the references are left out.
    """
    names = [n for n in results["scored_controllers"] if n not in results["references"]]
    if not names:
        return []
    lines = [
        "| robot | tasks | " + " | ".join(f"{n} ({_best_variant(results, n)})" for n in names) + " | decision |",
        "|---|---|" + "---|" * len(names) + "---|",
    ]
    for robot, entry in results["robots"].items():
        for regime in ("binding", "free", "all"):
            summary = entry["summary"][regime]
            if not summary["tasks"]:
                continue
            winner = (summary.get("decision") or {}).get("winner")
            cells = []
            for name in names:
                stats = summary["controllers"].get(name, {}).get(_best_variant(results, name))
                cell = "–" if stats is None else _interval(stats["geometric_mean"])
                cells.append(f"**{cell}**" if name == winner else cell)
            lines.append(
                f"| {robot} | {regime}: {summary['tasks']} | " + " | ".join(cells) + f" | {verdict(summary)} |"
            )
    return lines


#: What the optimum knows that no controller does (elbowsat/controllers/optimal.py, true_plant.py).
OPTIMUM_KNOWS = (
    "On free tasks the optimum tracks to micro-radians because it knows what no controller does: it is solved"
    " offline on the true plant (its rigid-body model with the payload, its Ψ and its bounds) with the whole"
    " desired motion known in advance, from the measured start, and follows that plan with the solver's"
    " feedback gains; it does not know the disturbance w (nor its seed), and neither does any controller. The"
    " oracle knows the true plant too but only q_d now: the column × oracle is each run's cost over the"
    " oracle's RMS on the same task."
)


def caveats(results: Mapping[str, Any]) -> list[str]:
    """What the statistics can show, from the numbers of ``results``: the bullets of the report's caveats."""
    spec = results["spec"]
    cells = [
        (robot, regime, summary)
        for robot, entry in results["robots"].items()
        for regime, summary in entry["summary"].items()
        if summary["tasks"]
    ]
    if not cells:
        return []
    counts = "; ".join(
        f"{robot}: " + ", ".join(f"{regime} {s['caveats']['paired_tasks']}" for r, regime, s in cells if r == robot)
        for robot in results["robots"]
    )
    floor = {s["caveats"]["paired_tasks"]: s["caveats"]["smallest_p"] for _, _, s in cells}
    sizes = sorted(floor)
    floors = ", ".join(f"{_g(floor[n])} at n = {n}" for n in sizes)
    first = cells[0][2]["caveats"]
    alpha, m, resamples = first["alpha"], first["comparisons"], first["resamples"]
    lines = [
        f"- **Tasks per cell** (paired: every buildable controller has a ratio on each): {counts}.",
        f"- **The smallest p the test can give.** The two-sided exact Wilcoxon signed-rank test on n tasks cannot"
        f" go below 2/2ⁿ: {floors}.",
    ]
    if m >= 1:
        needed = next(n for n in range(1, 64) if 2.0 / 2.0**n <= alpha / m)
        lines[-1] += (
            f" A winner must be shown better than each of the m = {m} other buildable controller(s), and Holm's"
            f" first step asks for p ≤ {_g(alpha)}/{m} = {_g(alpha / m)}: a cell of fewer than {needed} tasks"
            " cannot name a winner."
        )
    n = sizes[-1]
    lines += [
        f"- **The bootstrap's resolution.** Each interval resamples the tasks {resamples} times, so its ends are"
        f" quantiles of {resamples} resampled statistics: a tail probability is resolved to 1/{resamples} at best,"
        f" and with n tasks a resample is one of at most C(2n − 1, n) multisets ({math.comb(2 * n - 1, n)} for"
        f" n = {n}). Where the n paired differences all have one sign, every resample has that sign and the interval"
        " excludes 1 at any level, however few the tasks: the reason a winner also needs the exact test.",
        _spread_caveat(spec),
        f"- **Winner and level.** A cell names a winner only where the controller with the lowest geometric mean is"
        f" shown better than every other buildable controller: Holm's step-down over those comparisons at"
        f" α = {_g(alpha)}, each step needing both the Wilcoxon p at or below its level and the paired bootstrap"
        " interval of the ratio at that level below 1. Otherwise the cell is *level*: the best and the controllers"
        " not shown worse than it by the same test. Level does not mean equal: these tasks do not tell them apart.",
    ]
    return lines


def _spread_caveat(spec: Mapping[str, Any]) -> str:
    """The caveat on tuning's own spread, from the number of tuning seeds each robot had."""
    seeds = spec.get("tuning_seeds", 1)
    per_robot = seeds if isinstance(seeds, Mapping) else {robot: seeds for robot in spec["robots"]}
    once = [robot for robot, count in per_robot.items() if count <= 1]
    several = [f"{robot} {count} times" for robot, count in per_robot.items() if count > 1]
    told = []
    if once:
        told.append(
            f"once on {', '.join(once)} (one run of {spec['trials']} trials seeded from the seed {spec['seed']})"
        )
    if several:
        told.append(
            f"on {', '.join(several)}, with as many tuning seeds (the spread across them is in each robot's part)"
        )
    return (
        f"- **Tuning has its own spread.** Each tuned controller was tuned {'; and '.join(told)}. Another tuning"
        " seed gives other gains; the differences between tuned controllers include that spread, which none of"
        " these intervals (over the test tasks) contains: where a robot was tuned once, a verdict between tuned"
        " controllers holds for these tuned gains, not for the controllers' best."
    )


def render_report(results: Mapping[str, Any], figures: Mapping[str, list[str]] | None = None) -> str:
    """The Markdown of the report."""
    spec = results["spec"]
    level = f"{CONFIDENCE:.0%}"
    lines = [
        "# Benchmark report",
        "",
        f"Generated by `elbowsat benchmark` from a spec of {len(spec['robots'])} robot(s), {spec['trials']} tuning"
        f" trials per controller, {spec['train']} training and {spec['test']} held-out tasks per robot, seed"
        f" {spec['seed']} (fingerprint {results['fingerprint']}).",
        "",
        f"Each number is a run's cost over the reference's RMS ‖p‖ on the same task (1 = as good as the reference)."
        f" A run that failed, diverged or went past a bound costs {PENALTY:g} rad; one that did not settle costs"
        f" {NOT_SETTLED_FACTOR:g} × its RMS. The reference's own ratio is its RMS over itself, exactly 1, settled or"
        f" not. Intervals are {level} bootstrap intervals over the tasks: BCa for the geometric mean, percentile for"
        " the IQM (the mean of the middle half of the ratios), the paired ratios and the probabilities of"
        " improvement. Compute is the controller's time per sample (a reference's offline solve spread over the"
        " samples; not the plant's step) over one `rnea` call on the robot timed right after each sample, in the"
        " same job (the median over the tasks).",
        "",
        f"Tuned: {', '.join(results['tuned']) or 'none'}. References (not tuned):"
        f" {', '.join(results['references']) or 'none'}. Reading the future of q_d:"
        f" {', '.join(results['needs_future']) or 'none'}.",
    ]
    for note in results.get("notes", []):
        lines += ["", f"**Note:** {note}"]
    bullets = caveats(results)
    if bullets:
        lines += ["", "## What these statistics can show", "", *bullets]
    table = headline(results)
    if table:
        lines += [
            "",
            "## Summary",
            "",
            f"Geometric mean × ref [{level} CI] of each buildable controller at its best variant; a cell's winner in"
            " bold, and the decision (see above for what *level* means).",
            "",
            *table,
        ]
    for robot, entry in results["robots"].items():
        lines += ["", f"## {robot}"]
        for regime, summary in entry["summary"].items():
            if not summary["tasks"]:
                continue
            refs = ", ".join(f"{k} on {v}" for k, v in summary["references"].items() if v)
            fallbacks = summary.get("fallbacks") or {}
            if fallbacks:
                refs += "; the oracle stood in where the optimum " + ", ".join(
                    f"{why} ({n})" for why, n in fallbacks.items()
                )
            if summary.get("reference_not_settled"):
                refs += f"; the reference did not settle on {summary['reference_not_settled']}"
            lines += [
                "",
                f"### {regime} tasks: {summary['tasks']} (reference: {refs or 'none'};"
                f" unscored: {summary['unscored']})",
                "",
            ]
            to_oracle = regime == "free" and bool(summary["references"].get("optimal"))
            if to_oracle:
                lines += [OPTIMUM_KNOWS, ""]
            lines += _table(summary, to_oracle)
            lines += ["", *_decision(summary)]
            lines += _pairs(summary)
        tuning = entry.get("tuning", {})
        if tuning:
            lines += ["", "Tuning (training objective, the geometric mean of RMS ‖p‖ in rad):", ""]
            lines += ["| controller | best trial | objective | gains |", "|---|---|---|---|"]
            for name, best in tuning.items():
                gains = ", ".join(f"{k} = {_gains(v)}" for k, v in best["gains"].items())
                lines.append(f"| {name} | {best['number']} | {_g(best['value'])} | {gains} |")
        lines += render_tuning(entry)
        for path in (figures or {}).get(robot, []):
            lines += ["", f"![{Path(path).stem}]({path})"]
    return "\n".join(lines) + "\n"


def _gains(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(f"{x:.3g}" for x in value) + "]"
    return f"{value:.3g}"


def write_report(results: Mapping[str, Any], directory: Path, *, figures: bool = True) -> Path:
    """Draw the figures (unless ``figures`` is false) and write ``directory/report.md``."""
    drawn = save_figures(results, directory) if figures else None
    text = render_report(results, drawn).encode()
    return atomic_write(directory / REPORT_FILE, lambda handle: handle.write(text))
