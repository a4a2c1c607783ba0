"""docs/figures/claims.md: each claim of the seed beside ours, with a verdict, read from the
figures' own files (``figN.md`` in the same folder), so it is remade by every ``swarm figures``
and cannot drift from the numbers it cites (tests/deploy/test_claims.py).

Verdicts (the figure files hold means and 95 % intervals; Figure 3's also the paired
difference A-CMOMMT - Local):

- an order claim "X above Y": *holds* when X's interval lies wholly above Y's, *does not
  hold* when Y's lies wholly above X's, *undecided* when they overlap (a paired difference
  over the same seeds, or more seeds, decides); where a figure gives the paired difference
  (fig3.md: A-CMOMMT - Local, seed by seed), its interval decides that pair instead;
- a value claim ("about 59 %"): *holds* when the seed's value lies inside our interval;
  otherwise *does not hold* (by how much is said);
- a claim measured without noise (box pushing: the adaptive phase draws no random number;
  GLA distortion of one training set): the measure against the seed's statement.

A figure file that is missing, or lacks the row a claim reads, makes that claim
*undecided* and says what is missing: the claims page is always written.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

HOLDS, FAILS, UNDECIDED = "holds", "does not hold", "undecided"
_NUM = r"[-+]?\d+(?:\.\d+)?"
_CELL = re.compile(rf"({_NUM})\s*[\[(]\s*({_NUM})\s*(?:,\s*|-)\s*({_NUM})\s*[\])]")


class Missing(Exception):
    """A figure file or a row of it that a claim needs."""


@dataclass(frozen=True)
class Est:
    mean: float
    lo: float
    hi: float

    def __str__(self) -> str:
        return f"{self.mean:.3f} [{self.lo:.3f}, {self.hi:.3f}]"


@dataclass
class Row:
    figure: int
    claim: str
    paper: str
    ours: str = "-"
    interval: str = "-"
    verdict: str = UNDECIDED
    why: str = ""
    seeds: str = ""  # where a row's evidence has seeds of its own (else its figure's "Seeds:" line)


# --- reading the figure files -------------------------------------------------------------
class Figure:
    def __init__(self, folder: Path, number: int):
        self.number = number
        self.path = folder / f"fig{number}.md"
        self.text = self.path.read_text(encoding="utf-8") if self.path.is_file() else None

    def tables(self) -> list[list[dict[str, str]]]:
        """Every table of the file, each as header -> cell per row."""
        if self.text is None:
            raise Missing(f"fig{self.number}.md is not in the folder (`swarm figures {self.number}` makes it)")
        blocks: list[list[str]] = [[]]
        for ln in self.text.splitlines():
            if ln.strip().startswith("|"):
                blocks[-1].append(ln.strip())
            elif blocks[-1]:
                blocks.append([])
        out = []
        for lines in (b for b in blocks if len(b) >= 3):
            head = [c.strip() for c in lines[0].strip("|").split("|")]
            rows = [dict(zip(head, cells)) for cells in ([c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:])
                    if len(cells) == len(head)]
            out.append(rows)
        if not out:
            raise Missing(f"fig{self.number}.md has no table")
        return out

    def table(self, column: str | None = None) -> list[dict[str, str]]:
        """The first table (with `column`, the first that has it)."""
        for rows in self.tables():
            if column is None or (rows and column in rows[0]):
                return rows
        raise Missing(f"fig{self.number}.md has no table with a column {column!r}")

    def line(self, prefix: str) -> str:
        for ln in (self.text or "").splitlines():
            if ln.startswith(prefix):
                return ln[len(prefix):].strip()
        return ""

    def find(self, column: str | None = None, **match: str) -> dict[str, str]:
        for row in self.table(column):
            if all(row.get(k, "").startswith(v) for k, v in match.items()):
                return row
        raise Missing(f"fig{self.number}.md has no row {match}")


def est(cell: str) -> Est:
    m = _CELL.search(cell)
    if not m:
        raise Missing(f"no mean and interval in {cell!r}")
    return Est(*(float(g) for g in m.groups()))


def first_number(cell: str) -> float:
    m = re.search(r"-?\d+(?:\.\d+)?", cell)
    if not m:
        raise Missing(f"no number in {cell!r}")
    return float(m.group())


# --- verdict rules --------------------------------------------------------------------------
def above(x: Est, y: Est) -> str:
    """X above Y: by disjoint intervals."""
    if x.lo > y.hi:
        return HOLDS
    if y.lo > x.hi:
        return FAILS
    return UNDECIDED


def all_of(verdicts: list[str]) -> str:
    """A claim made of parts: holds if every part holds, fails if any fails, else undecided."""
    if verdicts and all(v == HOLDS for v in verdicts):
        return HOLDS
    return FAILS if FAILS in verdicts else UNDECIDED


def value(paper: float, ours: Est) -> tuple[str, str]:
    if ours.lo <= paper <= ours.hi:
        return HOLDS, f"{paper:.2f} lies inside our interval"
    side = "above" if ours.lo > paper else "below"
    gap = ours.lo - paper if side == "above" else paper - ours.hi
    return FAILS, f"ours is {side} the seed's {paper:.2f} (interval {gap:.3f} away)"


def _margin(x: Est, y: Est) -> str:
    return f"{x.mean - y.mean:+.3f} (intervals {'apart' if x.lo > y.hi or y.lo > x.hi else 'overlap'})"


_UNDECIDED_ORDER = ("intervals overlap: a paired difference over the same seeds (per-seed results, "
                    "which the committed files do not hold) or more seeds would decide")


# --- the claims, figure by figure ---------------------------------------------------------
PAIRED = "A-CMOMMT - Local"  # fig3.md's paired table


def _paired_source(folder: Path, f: "Figure") -> "Figure":
    """fig3.md, or fig3_paired.md (bench/fig3_paired.py: the pair on more seeds) where it has more seeds."""
    extra = Figure(folder, 3)
    extra.path = folder / "fig3_paired.md"
    extra.text = extra.path.read_text(encoding="utf-8") if extra.path.is_file() else None

    def seeds(fig: Figure) -> int:
        try:
            return max(int(r["A-CMOMMT ahead"].split(" of ")[1]) for r in fig.table("A-CMOMMT ahead"))
        except (Missing, KeyError, IndexError, ValueError):
            return 0

    return extra if extra.text is not None and seeds(extra) > seeds(f) else f


def fig3(folder: Path) -> list[Row]:
    f = Figure(folder, 3)
    pf = _paired_source(folder, f)
    rows = []
    for motion in ("random", "linear"):
        for ratio in ("1", "2"):
            r = Row(3, f"A-CMOMMT performs best for n/m > 1/2 ({motion} targets, n/m = {ratio})",
                    "best of the four (\"performed best for a ratio ... greater than 1/2\")")
            try:
                row = f.find(**{"target motion": motion, "n/m": ratio})
                a = est(row["A-CMOMMT"])
                others = {k: est(row[k]) for k in ("Local (unweighted force vectors)", "Random", "Fixed")}
                runner = max(others, key=lambda k: others[k].mean)
                r.ours = f"A-CMOMMT {a}; next {runner.split(' (')[0]} {others[runner]}"
                r.interval = "A-CMOMMT - " + runner.split(" (")[0] + " " + _margin(a, others[runner])
                parts = {k: above(a, e) for k, e in others.items()}
                r.why = _UNDECIDED_ORDER
                try:  # the paired difference against Local, where the figure has it, decides that pair
                    d = pf.find(PAIRED, **{"target motion": motion, "n/m": ratio})
                    diff, ahead = est(d[PAIRED]), d["A-CMOMMT ahead"]
                    parts["Local (unweighted force vectors)"] = HOLDS if diff.lo > 0 else FAILS if diff.hi < 0 else UNDECIDED
                    r.interval = f"A-CMOMMT - Local paired: {diff.mean:+.3f} [{diff.lo:+.3f}, {diff.hi:+.3f}], " \
                                 f"A-CMOMMT ahead on {ahead} seeds ({pf.path.name})"
                    if pf is not f:
                        r.seeds = f"{_seeds_short(f)} (the four); {_seeds_short(pf)} (the pair)"
                    r.why = "the paired difference's interval contains 0: more seeds would decide"
                    if any(v.startswith("undecided: a tie") for v in d.values()):  # bench/fig3_paired.py's verdict
                        r.why = ("a tie: the paired difference's interval contains 0 and no feasible number of "
                                 f"seeds decides it ({pf.path.name})")
                except Missing:
                    pass
                r.verdict = all_of(list(parts.values()))
                r.why = r.why if r.verdict == UNDECIDED else ""
            except Missing as e:
                r.why = str(e)
            rows.append(r)
    r = Row(3, "both force-vector approaches (A-CMOMMT, Local) above Random and Fixed, every setting",
            "above both control cases")
    try:
        verdicts, margins = [], []
        for row in f.table("A-CMOMMT"):
            for appr in ("A-CMOMMT", "Local (unweighted force vectors)"):
                for ctl in ("Random", "Fixed"):
                    x, y = est(row[appr]), est(row[ctl])
                    verdicts.append(above(x, y))
                    margins.append(x.lo - y.hi)
        r.ours = f"{verdicts.count(HOLDS)} of {len(verdicts)} (approach, control, setting) triples apart"
        r.interval = f"smallest gap between the intervals {min(margins):+.3f}"
        r.verdict = all_of(verdicts)
    except Missing as e:
        r.why = str(e)
    rows.append(r)
    return rows


def fig5(folder: Path) -> list[Row]:
    f = Figure(folder, 5)
    col = "ours: mean (95% interval)"

    def lazy() -> list[tuple[str, Est]]:
        got = [(row["memory"], est(row[col])) for row in f.table() if row["policy"].startswith("lazy Q")]
        if not got:
            raise Missing("fig5.md has no lazy Q rows")
        return got

    rows = []
    for name, label in (("random", "Random"), ("local-blind", "the robot-unaware Local (local-blind)")):
        r = Row(5, f"lazy Q above {label}", "lazy Q about 50 %, above it")
        try:
            ref = est(f.find(policy=name)[col])
            parts = lazy()
            verdicts = [above(e, ref) for _, e in parts]
            r.ours = "; ".join(f"{m}: {e.mean:.3f}" for m, e in parts) + f" vs {name} {ref}"
            r.interval = f"{verdicts.count(FAILS)} of {len(parts)} memory sizes wholly below, " \
                         f"{verdicts.count(HOLDS)} wholly above"
            r.verdict = all_of(verdicts)
            r.why = _UNDECIDED_ORDER if r.verdict == UNDECIDED else ""
        except Missing as e:
            r.why = str(e)
        rows.append(r)
    r = Row(5, "lazy Q rises with the memory size (100 -> 900 pairs)", "rises")
    try:
        parts = lazy()
        (m0, e0), (m1, e1) = parts[0], parts[-1]
        r.ours = " -> ".join(f"{e.mean:.3f}" for _, e in parts) + f" ({m0} to {m1} pairs)"
        r.interval = f"{m1} - {m0}: " + _margin(e1, e0)
        r.verdict = above(e1, e0)
        r.why = ("one memory per experiment on tuning seeds; overlapping intervals: more experiments per point "
                 "would decide") if r.verdict == UNDECIDED else ""
    except Missing as e:
        r.why = str(e)
    rows.append(r)
    return rows


def fig8(folder: Path) -> list[Row]:
    f = Figure(folder, 8)
    r = Row(8, "GLA distortion below 1000 from 256 states on, falling with the codebook size",
            "below 1000 for 256 states or more")
    try:
        table = [(int(row["states"]), first_number(row["training: mean squared distance"]),
                  first_number(row["test: mean squared distance"])) for row in f.table()]
        first_below = {k: min((s for s, *d in table if d[i] < 1000), default=None)
                       for i, k in enumerate(("training", "test"))}
        falls = all(b[1] < a[1] and b[2] < a[2] for a, b in zip(table, table[1:]))
        r.ours = f"first below 1000 at {first_below['training']} (training), {first_below['test']} (test) states"
        r.interval = "none: one training set (tuning seed 1000), test set tuning seed 1001"
        ok = first_below["training"] == 256 and first_below["test"] == 256 and falls
        r.verdict = HOLDS if ok else FAILS
        r.why = "" if ok else "the threshold or the steady fall differs"
    except Missing as e:
        r.why = str(e)
    return [r]


def fig10(folder: Path) -> list[Row]:
    f = Figure(folder, 10)
    col = "ours: mean (95% interval)"
    rows = []
    for states in ("16", "64", "256"):
        r = Row(10, f"VQQL experiment 1, {states} states, reaches about 59 % within 1000 trials", "about 59 %")
        try:
            e = est(f.find(states=states, trials="1000")[col])
            r.ours, (r.verdict, r.interval) = str(e), value(0.59, e)
        except Missing as err:
            r.why = str(err)
        rows.append(r)
    r = Row(10, "1024 states cannot reach 59 % within 1000 trials", "below 59 % after 1000 trials")
    try:
        e = est(f.find(states="1024", trials="1000")[col])
        r.ours = str(e)
        inside, text = value(0.59, e)
        r.interval = text
        r.verdict = HOLDS if e.hi < 0.59 else FAILS  # 0.59 inside (it reaches about 59 %) or below our interval
    except Missing as err:
        r.why = str(err)
    rows.append(r)
    r = Row(10, "larger codebooks learn more slowly (after 100 trials: 16 above 256 above 1024 states)",
            "slower learning with more states")
    try:
        e = {s: est(f.find(states=s, trials="100")[col]) for s in ("16", "256", "1024")}
        r.ours = "; ".join(f"{s}: {v}" for s, v in e.items())
        r.interval = f"16 - 256: {_margin(e['16'], e['256'])}; 256 - 1024: {_margin(e['256'], e['1024'])}"
        r.verdict = all_of([above(e["16"], e["256"]), above(e["256"], e["1024"])])
        r.why = "each cell is one training run (tuning seed 1000): training-seed variance is not in the interval"
    except Missing as err:
        r.why = str(err)
    rows.append(r)
    return rows


def _fig12_rises(f: "Figure") -> list[Row]:
    """One "rises with states" row per trial count of fig12.md's trials table, decided by its 2048 - 64
    paired over the training runs; [] when the file has no such table."""
    try:
        table = f.table("2048 - 64")
    except Missing:
        return []
    rows = []
    for t in table:
        r = Row(12, f"VQQL experiment 2 rises with the number of states (64 -> 2048), after {t['trials']} trials",
                "about 40 % -> 65 % (the seed gives no trial count)")
        try:
            e = [est(t[f"{n} states"]) for n in (64, 256, 1024, 2048)]
            d = est(t["2048 - 64"])
            r.ours = " -> ".join(f"{v.mean:.3f}" for v in e)
            r.interval = f"2048 - 64 paired over the training runs: {t['2048 - 64']}"
            r.verdict = HOLDS if d.lo > 0 else FAILS if d.hi < 0 else UNDECIDED
            r.why = ("the paired difference's interval contains 0: more training runs per size would decide"
                     if r.verdict == UNDECIDED else "")
        except (Missing, KeyError) as err:
            r.why = str(err)
        rows.append(r)
    return rows


def fig12(folder: Path) -> list[Row]:
    f = Figure(folder, 12)
    col = "ours: mean (95% interval)"
    paper = {"64": 0.40, "256": 0.50, "1024": 0.60, "2048": 0.65}
    rows = _fig12_rises(f)
    if not rows:  # a fig12.md of one trial count: the intervals of its one table
        r = Row(12, "VQQL experiment 2 rises with the number of states (64 -> 2048)", "about 40 % -> 65 %")
        try:
            e = {s: est(f.find(states=s)[col]) for s in paper}
            r.ours = " -> ".join(f"{v.mean:.3f}" for v in e.values())
            r.interval = "2048 - 64: " + _margin(e["2048"], e["64"])
            r.verdict = above(e["2048"], e["64"])
            r.why = ("the intervals are over per-training-run means (fig12.md's seeds): more training runs per "
                     "size would decide") if r.verdict == UNDECIDED else ""
        except Missing as err:
            r.why = str(err)
        rows.append(r)
    r = Row(12, "VQQL experiment 2's values per size", ", ".join(f"{s}: {v:.0%}" for s, v in paper.items()))
    try:
        e = {s: est(f.find(states=s)[col]) for s in paper}
        inside = [s for s in paper if value(paper[s], e[s])[0] == HOLDS]
        r.ours = "; ".join(f"{s}: {v}" for s, v in e.items())
        r.interval = f"the seed's value inside our interval at {', '.join(inside) or 'no size'}"
        r.verdict = HOLDS if len(inside) == len(paper) else FAILS
    except Missing as err:
        r.why = str(err)
    rows.append(r)
    return rows


def _fig14_paired(f: "Figure", order: list[str]) -> list[tuple[Est, str]]:
    """fig14.md's paired difference and wins for each adjacent pair of ``order``; [] when any is missing."""
    try:
        rows = [f.find("difference", pair=f"{x} - {y}") for x, y in zip(order, order[1:])]
        return [(est(row["difference"]), row["first ahead"]) for row in rows]
    except (Missing, KeyError):
        return []


FIG14_PAPER = {"a-cmommt": 0.71, "lazyq": 0.50, "vqql-2attr-16": 0.59, "vqql-6attr-2048": 0.64}  # section 2.4's text


def _fig14_undecided(order: list[str], paired: list[tuple[Est, str]]) -> str:
    """What would decide the pairs whose paired interval contains 0, or that it is a tie (deploy/_stats)."""
    from ._stats import TIE_FACTOR, seeds_to_decide

    says = []
    for (x, y), (d, ahead) in zip(zip(order, order[1:]), paired):
        if d.lo > 0 or d.hi < 0:
            continue
        seeds = int(ahead.split(" of ")[1])
        need = seeds_to_decide(d.mean, d.lo, d.hi, seeds)
        said = (f"{x} - {y} is a tie: its paired interval contains 0, and excluding 0 at that mean would take "
                f"about {need:.0f} seeds" if need > TIE_FACTOR * seeds else
                f"{x} - {y}'s paired interval contains 0: about {need:.0f} seeds would decide it")
        gap = FIG14_PAPER[x] - FIG14_PAPER[y]
        if not d.lo <= gap <= d.hi:
            said += f" (the seed's own gap, {gap:+.2f}, lies outside that interval)"
        says.append(said)
    return "; ".join(says)


def fig14(folder: Path) -> list[Row]:
    f = Figure(folder, 14)
    rows = []
    order = ["a-cmommt", "vqql-6attr-2048", "vqql-2attr-16", "lazyq"]
    r = Row(14, "order A-CMOMMT > VQQL 2048 states > VQQL 16 states > lazy Q", "71 % > 64-65 % > 59 % > 50 %")
    try:
        e = {a: est(f.find(approach=a)["ours"]) for a in order}
        parts = [above(e[x], e[y]) for x, y in zip(order, order[1:])]
        r.ours = " ; ".join(f"{a} {e[a].mean:.3f}" for a in order)
        r.interval = "; ".join(f"{x} - {y}: {_margin(e[x], e[y])}" for x, y in zip(order, order[1:]))
        r.why = _UNDECIDED_ORDER
        paired = _fig14_paired(f, order)
        if paired:  # the paired differences, where the figure has them, decide each pair
            parts = [HOLDS if d.lo > 0 else FAILS if d.hi < 0 else UNDECIDED for d, _ in paired]
            r.interval = "paired: " + "; ".join(f"{x} - {y}: {d.mean:+.3f} [{d.lo:+.3f}, {d.hi:+.3f}], first ahead "
                                                f"on {ahead}" for (x, y), (d, ahead) in zip(zip(order, order[1:]), paired))
            r.why = _fig14_undecided(order, paired)
        r.verdict = all_of(parts)
        r.why = r.why if r.verdict == UNDECIDED else ""
    except Missing as err:
        r.why = str(err)
    rows.append(r)
    for a, paper in FIG14_PAPER.items():
        r = Row(14, f"{a}'s value", f"{paper:.0%}")
        try:
            e = est(f.find(approach=a)["ours"])
            r.ours, (r.verdict, r.interval) = str(e), value(paper, e)
        except Missing as err:
            r.why = str(err)
        rows.append(r)
    return rows


def _boxpush(folder: Path, number: int, checks: list[tuple[str, str, str, callable]]) -> list[Row]:
    f = Figure(folder, number)
    col = "ours (learning twin)"
    rows = []
    for claim, paper, measure, test in checks:
        r = Row(number, claim, paper, interval="none: deterministic (seeds 1-3 give the same pushes)")
        try:
            row = f.find(measure=measure)
            r.ours = f"{measure}: {row[col]} (ablation twin: {row['ours (ablation twin)']})"
            r.verdict = HOLDS if test(row) else FAILS
        except (Missing, KeyError, ValueError) as err:
            r.why = str(err)
        rows.append(r)
    return rows


def _num(row: dict, col: str = "ours (learning twin)") -> float:
    return first_number(row[col])


def fig21(folder: Path) -> list[Row]:
    def pause_follows_delta_slow(row):  # both twins: measured pauses == theta / delta_slow
        exp = Figure(folder, 21).find(measure="expected pause from delta_slow")
        numbers = [re.findall(r"\d+\.\d+", r[c]) for r in (row, exp) for c in ("ours (learning twin)", "ours (ablation twin)")]
        return numbers[0] == numbers[2] and numbers[1] == numbers[3] and bool(numbers[0])
    return _boxpush(folder, 21, [
        ("Experiment 1: BLUE takes over GREEN's end and pushes both ends while GREEN is dead",
         "both ends, back and forth", "BLUE's pushes while GREEN is dead", lambda row: _num(row) > 0),
        ("Experiment 1: BLUE's pause before taking over is set by delta_slow",
         "a brief pause, \"dependent upon delta_slow\"", "BLUE's pause", pause_follows_delta_slow),
        ("Experiment 1: BLUE returns to one end when GREEN is back (the figure is written only if it does)",
         "\"now just pushing one side\"",
         "GREEN back", lambda row: _num(row) >= 0),
    ])


def fig23(folder: Path) -> list[Row]:
    def lower_rate(row):
        before, after = (float(x) for x in re.findall(r"\d+\.\d+", row["ours (learning twin)"])[:2])
        return after < before
    return _boxpush(folder, 23, [
        ("Experiment 2: BLUE pushes less often with GENGHIS than with GREEN", "\"much less frequently\"",
         "BLUE's push rate", lower_rate),
        ("Experiment 2: no takeover of GENGHIS's end while GENGHIS pushes", "0 (\"prevents BLUE from taking over\")",
         "BLUE takes over GENGHIS's end", lambda row: _num(row) == 0),
        ("Experiment 2: the box stays aligned", "\"more or less aligned\"", "ticks over the misalignment limit",
         lambda row: _num(row) == 0),
        ("Experiment 2: GENGHIS goes home once BLUE is gone (the figure is written only if it does)", "goes home",
         "GENGHIS goes home",
         lambda row: _num(row) >= 0),
    ])


FIGURES = (3, 5, 8, 10, 12, 14, 21, 23)
CLAIMS = {3: fig3, 5: fig5, 8: fig8, 10: fig10, 12: fig12, 14: fig14, 21: fig21, 23: fig23}


def _seeds_short(fig: Figure) -> str:
    text = fig.line("Seeds:")
    token = r"\d+(?:i\+\d+|\+i)?"  # 1000+i, 3i+1: fig5's per-experiment seeds
    found = [f"{kind} {span}" for kind, span in
             re.findall(rf"(evaluation|tuning) seeds?\s*\**\s*({token}(?:\s*(?:-|to)\s*{token})?)", text)]
    return "; ".join(dict.fromkeys(found)) or "-"


def claims_markdown(folder: Path) -> str:
    folder = Path(folder)
    figs = {n: Figure(folder, n) for n in FIGURES}
    rows = [r for n in FIGURES for r in CLAIMS[n](folder)]
    count = {v: sum(r.verdict == v for r in rows) for v in (HOLDS, FAILS, UNDECIDED)}
    out = ["# The seed's claims beside ours", "",
           "Made by `swarm figures` (deploy/_claims.py) from the figure files in this folder; do not edit. "
           f"{len(rows)} claims: {count[HOLDS]} hold, {count[FAILS]} do not hold, {count[UNDECIDED]} undecided.", "",
           "How a verdict is decided: an order (X above Y) holds when X's 95 % interval lies wholly above Y's, "
           "does not hold when Y's lies wholly above X's, and is undecided when they overlap (the committed "
           "files hold means and intervals, not per-seed values, so no paired difference is formed here); a "
           "value (\"about 59 %\") holds when the seed's value lies inside our interval; box pushing draws no "
           "random number, so its measures are compared as they are.", "",
           "| fig | claim | paper | ours | interval or difference | seeds | verdict |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        verdict = r.verdict + ((f": {r.why}" if r.verdict == UNDECIDED else f" ({r.why})") if r.why else "")
        seeds = r.seeds or (_seeds_short(figs[r.figure]) if figs[r.figure].text is not None else "-")
        out.append(f"| {r.figure} | {r.claim} | {r.paper} | {r.ours} | {r.interval} | {seeds} | {verdict} |")
    out += ["", "## Commands and seeds behind each figure's rows", ""]
    for n, fig in figs.items():
        if fig.text is None:
            out.append(f"- Figure {n}: no fig{n}.md here (`swarm figures {n}`).")
            continue
        out.append(f"- Figure {n} ([fig{n}.md](fig{n}.md)): {fig.line('Command:').rstrip('.')}. Seeds: {fig.line('Seeds:')}")
        paired = _paired_source(folder, fig) if n == 3 else fig
        if paired is not fig:
            out.append(f"- Figure 3's paired difference on more seeds ([{paired.path.name}]({paired.path.name})): "
                       f"{paired.line('Command:').rstrip('.')}. Seeds: {paired.line('Seeds:')}")
    return "\n".join(out) + "\n"


def write_claims(folder: Path) -> Path:
    path = Path(folder) / "claims.md"
    path.write_text(claims_markdown(folder), encoding="utf-8")
    return path
