"""The benchmark's report: ``DIR/report.md`` from ``results.json``, with its figures.

The page is written from the results alone (plain data); the figures come from
:mod:`elbowsat.viz.benchmark`. Every figure on the page is a number of the results, none is typed in.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from elbowsat._io import atomic_write
from elbowsat.benchmark.convergence import render_tuning, save_best_so_far
from elbowsat.benchmark.objective import NOT_SETTLED_FACTOR, PENALTY
from elbowsat.benchmark.stats import CONFIDENCE

__all__ = ["REPORT_FILE", "headline", "render_report", "save_figures", "write_report"]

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
    from elbowsat.viz.benchmark import plot_ecdf, plot_tuned_vs_defaults, save_figure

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
            figure, _ = plot_ecdf(entry["scores"], labels, regime=regime, title=f"{robot}: {regime} tasks")
            name = f"{FIGURES_DIR}/{key}_ecdf_{regime}.png"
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


def _table(summary: Mapping[str, Any], tuned: list[str]) -> list[str]:
    lines = [
        "| controller | gains | geometric mean × ref [95 % CI] | median | p90 | worst | settled | past a bound |"
        " failed | compute / rnea |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, variants in summary["controllers"].items():
        for variant, s in variants.items():
            lines.append(
                f"| {name} | {variant} | {_interval(s['geometric_mean'])} | {_g(s['median'])} | {_g(s['p90'])} |"
                f" {_g(s['worst'])} | {s['settle_rate']:.0%} | {s['violations']} | {s['failed']} |"
                f" {_g(s['compute_per_sample_rnea'])} |"
            )
    return lines


def _wins(summary: Mapping[str, Any]) -> list[str]:
    names = list(summary["controllers"])
    if len(names) < 2:
        return []
    lines = [
        "Win rate of the row's controller against the column's on the same tasks (each at its best variant;"
        " a tie counts half), with the paired Wilcoxon p:",
        "",
        "| | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for a in names:
        cells = []
        for b in names:
            w = summary["wins"].get(a, {}).get(b)
            cells.append("" if w is None else f"{w['win_rate']:.0%} (p {_g(w['p_value'])})")
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    return lines


def _best_variant(results: Mapping[str, Any], name: str) -> str:
    return "tuned" if name in results["tuned"] else "defaults"


def headline(results: Mapping[str, Any]) -> list[str]:
    """One table: per robot and regime, each buildable controller's geometric mean × ref at its best variant.

    A controller's best variant is ``tuned`` where it was tuned. The lowest of each row is in bold;
    the references are left out.
    """
    names = [n for n in results["scored_controllers"] if n not in results["references"]]
    if not names:
        return []
    lines = [
        "| robot | tasks | " + " | ".join(f"{n} ({_best_variant(results, n)})" for n in names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    for robot, entry in results["robots"].items():
        for regime in ("binding", "free", "all"):
            summary = entry["summary"][regime]
            if not summary["tasks"]:
                continue
            cells = []
            for name in names:
                stats = summary["controllers"].get(name, {}).get(_best_variant(results, name))
                cell = "–" if stats is None else _interval(stats["geometric_mean"])
                cells.append(f"**{cell}**" if name == summary["best_buildable"] else cell)
            lines.append(f"| {robot} | {regime}: {summary['tasks']} | " + " | ".join(cells) + " |")
    return lines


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
        f"Each number is a run's RMS ‖p‖ over the reference's on the same task (1 = as good as the reference)."
        f" A run that failed, diverged or went past a bound counts {PENALTY:g} rad; one that did not settle counts"
        f" {NOT_SETTLED_FACTOR:g} × its RMS. Intervals are {level} BCa bootstrap intervals of the geometric mean."
        " Compute is the controller's time per sample (a reference's offline solve spread over the samples; not"
        " the plant's step) over one `rnea` call on the robot timed right after each sample, in the same job"
        " (the median over the tasks).",
        "",
        f"Tuned: {', '.join(results['tuned']) or 'none'}. References (not tuned):"
        f" {', '.join(results['references']) or 'none'}. Reading the future of q_d:"
        f" {', '.join(results['needs_future']) or 'none'}.",
    ]
    for note in results.get("notes", []):
        lines += ["", f"**Note:** {note}"]
    table = headline(results)
    if table:
        lines += [
            "",
            "## Summary",
            "",
            f"Geometric mean × ref [{level} CI] of each buildable controller at its best variant; the best of each"
            " row in bold.",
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
            lines += [
                "",
                f"### {regime} tasks: {summary['tasks']} (reference: {refs or 'none'};"
                f" unscored: {summary['unscored']})",
                "",
            ]
            lines += _table(summary, results["tuned"])
            lines += ["", f"Best buildable controller (not a reference): **{summary['best_buildable'] or '–'}**.", ""]
            lines += _wins(summary)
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
