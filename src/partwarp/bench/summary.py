"""Success statistics of a benchmark run: per row (method or oracle), over all trials and per
demonstration, and their Markdown tables."""

from __future__ import annotations

import math
import textwrap
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from partwarp.bench.config import ORACLE, UNAVAILABLE, TrialResult
from partwarp.skill.selection import describe


@dataclass(frozen=True)
class MethodSummary:
    """Success statistics of one row.

    ``rate`` +- ``standard_error`` (binomial) over the trials it could run on (``trials``;
    both None when there were none): ``unavailable`` counts those it could not (the oracle on
    objects without task frames), left out of every statistic; median transfer time (s) over
    trials without error; failure reason -> count; ``rate_solvable``: the success rate on the
    trials where the oracle succeeded (None without an oracle row), which sets geometrically
    impossible object pairs aside; ``paper_rate``: the success rate with clipping judged as the
    paper does (by the contact force alone, :mod:`partwarp.bench.success`);
    ``demo_rates``: the success rate of each demonstration's trials (index order),
    ``worst_demo_rate`` their minimum and ``demo_spread`` their standard deviation (0 for one);
    ``median_offset_m``: the median of the trials' ``offset_m`` (None without task frames).
    """

    method: str
    trials: int
    successes: int
    rate: float | None
    standard_error: float | None
    median_transfer_s: float | None
    failures: Mapping[str, int]
    rate_solvable: float | None = None
    paper_rate: float | None = None
    demo_rates: tuple[float, ...] = ()
    worst_demo_rate: float | None = None
    demo_spread: float | None = None
    median_offset_m: float | None = None
    unavailable: int = 0

    def rate_cell(self) -> str:
        """The success rate +- its standard error as a table shows it, or ``unavailable``."""
        if self.rate is None or self.standard_error is None:
            return UNAVAILABLE if self.unavailable else "-"
        cell = f"{self.rate:.3f} +- {self.standard_error:.3f}"
        return f"{cell} ({self.unavailable} {UNAVAILABLE})" if self.unavailable else cell


def summarize(results: Sequence[TrialResult], rows: Sequence[str]) -> list[MethodSummary]:
    """One :class:`MethodSummary` per row, in ``rows`` order."""
    solved = {r.trial for r in results if r.method == ORACLE and r.success}
    has_oracle = any(r.method == ORACLE for r in results)
    demos = sorted({r.demo for r in results})
    summaries = []
    for row in rows:
        everyone = [r for r in results if r.method == row]
        mine = [r for r in everyone if r.failure != UNAVAILABLE]
        n, k = len(mine), sum(r.success for r in mine)
        on_solved = [r.success for r in mine if r.trial in solved]
        rate = k / n if n else None
        times = [r.timings["transfer_s"] for r in mine if "transfer_s" in r.timings]
        offsets = [r.offset_m for r in mine if r.offset_m is not None]
        per_demo = tuple(float(np.mean(s)) for d in demos
                         if (s := [r.success for r in mine if r.demo == d]))
        summaries.append(MethodSummary(
            row, n, k, rate, math.sqrt(rate * (1 - rate) / n) if rate is not None else None,
            float(np.median(times)) if times else None,
            dict(Counter(r.failure for r in mine if r.failure).most_common()),
            float(np.mean(on_solved)) if has_oracle and on_solved else None,
            float(np.mean([r.paper_success for r in mine])) if n else None,
            per_demo, min(per_demo) if per_demo else None,
            float(np.std(per_demo)) if per_demo else None,
            float(np.median(offsets)) if offsets else None, len(everyone) - n))
    return summaries


def summary_table(summaries: Sequence[MethodSummary]) -> str:
    """A Markdown table of the summaries."""
    lines = ["| method | trials | success | worst demonstration | spread across demonstrations "
             "| success where the oracle succeeds | success by the paper's check "
             "| median offset (mm) | median transfer (s) | failures |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        failures = ", ".join(f"{k} {v}" for k, v in s.failures.items()) or "-"
        lines.append(f"| {s.method} | {s.trials} | {s.rate_cell()} | "
                     f"{_num(s.worst_demo_rate)} | {_num(s.demo_spread)} | "
                     f"{_num(s.rate_solvable)} | {_num(s.paper_rate)} | "
                     f"{_num(s.median_offset_m, 1000, '.1f')} | "
                     f"{_num(s.median_transfer_s, fmt='.2f')} | {failures} |")
    return "\n".join(lines)


def short_table(summaries: Sequence[MethodSummary], width: int = 80) -> str:
    """A plain-text table of the summaries for a terminal ``width`` characters wide: success,
    median offset and transfer time, and the failures (wrapped to fit)."""
    name = max([6, *(len(s.method) for s in summaries)])
    lines = [f"{'method':<{name}} trials {'success':<14} offset mm transfer s  failures"]
    for s in summaries:
        cells = (f"{s.method:<{name}} {s.trials:>6} {s.rate_cell():<14} "
                 f"{_num(s.median_offset_m, 1000, '.1f'):>9} "
                 f"{_num(s.median_transfer_s, fmt='.2f'):>10}  ")
        failures = ", ".join(f"{k} {v}" for k, v in s.failures.items()) or "-"
        wrapped = textwrap.wrap(failures, max(width - len(cells), 20))
        lines += [cells + wrapped[0], *(" " * len(cells) + more for more in wrapped[1:])]
    return "\n".join(lines)


def demo_table(results: Sequence[TrialResult], rows: Sequence[str],
               decisions: Mapping[int, Mapping[str, Mapping]] | None = None) -> str:
    """A Markdown table with a line per demonstration: each row's success rate on its trials
    and, given ``decisions`` (demonstration -> method -> what its skill decided, as
    :meth:`partwarp.bench.lessons.Lesson.decisions`), whether each skill settles and its
    relations (with their weights)."""
    methods = [r for r in rows if r != ORACLE]
    head = ["demonstration", "trials", *rows]
    if decisions:
        head += [f"{m}: settle, relations" for m in methods]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for d in sorted({r.demo for r in results}):
        mine = [r for r in results if r.demo == d]
        cells = [str(d), str(len({r.trial for r in mine}))]
        for row in rows:
            theirs = [r for r in mine if r.method == row]
            ok = [r.success for r in theirs if r.failure != UNAVAILABLE]
            cells.append(f"{np.mean(ok):.2f}" if ok else UNAVAILABLE if theirs else "-")
        if decisions:
            for m in methods:
                said = decisions.get(d, {}).get(m)
                cells.append("-" if said is None else
                             f"{'yes' if said['settle'] else 'no'}, "
                             + describe(said["relations"], said.get("weights") or ()))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def object_table(results: Sequence[TrialResult], rows: Sequence[str]) -> str:
    """A Markdown table with a line per imported test object (its ``source``: file or folder):
    its trials and each row's success rate on them; empty when no test object was imported."""
    lines = []
    for side in ("child", "parent"):
        sources = sorted({s for r in results if (s := getattr(r, side).get("source"))})
        for source in sources:
            mine = [r for r in results if getattr(r, side).get("source") == source]
            cells = [f"`{source}`", str(len({r.trial for r in mine}))]
            for row in rows:
                ok = [r.success for r in mine if r.method == row and r.failure != UNAVAILABLE]
                cells.append(f"{np.mean(ok):.2f}" if ok else UNAVAILABLE)
            lines.append("| " + " | ".join(cells) + " |")
    if not lines:
        return ""
    head = ["test object", "trials", *rows]
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head), *lines])


def _num(value: float | None, factor: float = 1.0, fmt: str = ".3f") -> str:
    return "-" if value is None else format(value * factor, fmt)


@dataclass(frozen=True)
class PerceptionSummary:
    """How perception did over a run's trials (each trial once): per part ("child/cup"), the
    mean, median and worst share of its points labelled right; the share of trials needing
    re-prompting (a part missing or overlapping); the median time of one scene (s)."""

    trials: int
    mean_accuracy: Mapping[str, float]
    median_accuracy: Mapping[str, float]
    worst_accuracy: Mapping[str, float]
    reprompt_rate: float
    median_perceive_s: float | None


def summarize_perception(results: Sequence[TrialResult]) -> PerceptionSummary | None:
    """The run's :class:`PerceptionSummary`, None when its labels were the truth's."""
    per_trial = {r.trial: r for r in results if r.reprompt is not None}
    if not per_trial:
        return None
    trials = list(per_trial.values())
    parts = dict.fromkeys(p for r in trials for p in r.labels or {})
    shares = {p: [r.labels[p] for r in trials if r.labels and p in r.labels] for p in parts}
    times = [r.timings["perceive_s"] for r in trials if "perceive_s" in r.timings]
    return PerceptionSummary(
        len(trials), {p: float(np.mean(v)) for p, v in shares.items()},
        {p: float(np.median(v)) for p, v in shares.items()},
        {p: float(np.min(v)) for p, v in shares.items()},
        float(np.mean([bool(r.reprompt) for r in trials])),
        float(np.median(times)) if times else None)


def perception_table(summary: PerceptionSummary) -> str:
    """A Markdown table of a :class:`PerceptionSummary`: a line per part."""
    lines = ["| part | mean label accuracy | median | worst |", "|---|---|---|---|"]
    lines += [f"| {p} | {summary.mean_accuracy[p]:.3f} | {summary.median_accuracy[p]:.3f} | "
              f"{summary.worst_accuracy[p]:.3f} |" for p in summary.mean_accuracy]
    time_s = _num(summary.median_perceive_s, fmt=".2f")
    return "\n".join([*lines, "", f"Trials needing re-prompting (a part missing or overlapping "
                      f"another): {summary.reprompt_rate:.3f} of {summary.trials}; median "
                      f"perception time of a scene {time_s} s."])
