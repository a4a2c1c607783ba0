"""What the learning figures say: each figure's text from its numbers, pure (no run, no file),
so a test can call it with plain values."""

from __future__ import annotations

from ._stats import interval, paired_difference


def fmt(values) -> str:
    """A table cell: the mean and its 95 % interval."""
    m, lo, hi = interval(values)
    return f"{m:.3f} ({lo:.3f}-{hi:.3f})"


def fig5_match(lazy: dict[int, float], ref: dict[str, float]) -> str:
    """Figure 5's "where we match" from the means: lazy Q per memory size, and the three fixed policies.

    The seed's order is random lowest, then local-blind, then lazy Q (about 50%), A-CMOMMT highest."""
    best_size = max(lazy, key=lazy.get)
    best, rnd, lb, top = lazy[best_size], ref["random"], ref["local-blind"], ref["a-cmommt"]
    below_random = [n for n in lazy if lazy[n] < rnd]
    match = []
    if top > max(best, lb):
        match.append(f"A-CMOMMT is highest ({top:.3f}; the seed: about 71%)")
    if not below_random:
        match.append(f"lazy Q is above random ({rnd:.3f}) at every memory size")
    text = ("Where we match: " + "; ".join(match) + ". " if match else "") + "Where not: "
    text += f"lazy Q reaches {best:.3f} at its best size ({best_size} pairs) against the seed's about 50%"
    if below_random:
        text += (f"; it is below random ({rnd:.3f}) at {len(below_random)} of {len(lazy)} memory sizes "
                 f"({', '.join(map(str, below_random))}; the seed: random lowest)")
    above_lb = [n for n in lazy if lazy[n] > lb]
    text += (f"; local-blind ({lb:.3f}) is above lazy Q at every size (the seed has it below). " if not above_lb
             else f"; lazy Q is above local-blind ({lb:.3f}) at {len(above_lb)} of {len(lazy)} sizes, as in the "
             "seed. ")
    text += ("One exploration run among fixed targets changes the count of observed targets only about 14 times "
             "in 900 steps, so almost every lower bound is 0 and the pessimistic choice has little to rank; the "
             "seed does not say how its memories avoided this.")
    if below_random:
        text += (" Below random: with no target in view the literal algorithm probes the memory too and copies the "
                 "action of an empty situation, which is often slow or turning; the wander-when-blind option lifts "
                 "lazy Q above random (bench/results/learning_eval.md).")
    return text


def fig8_body(curve: list[tuple[int, float, float, float, float]], samples: int) -> list[str]:
    """The .md of Figure 8 from its curve: (states, train MSE, test MSE, train distance, test distance)."""
    rows = ["| states | training: mean squared distance | test: mean squared distance | training: mean distance | "
            "test: mean distance | paper |", "|---|---|---|---|---|---|"]
    for c in curve:
        paper = "below 1000" if c[0] >= 256 else "-"
        rows.append(f"| {c[0]} | {c[1]:.0f} | {c[2]:.0f} | {c[3]:.1f} | {c[4]:.1f} | {paper} |")
    below = [c[0] for c in curve if c[1] < 1000]
    below_test = [c[0] for c in curve if c[2] < 1000]
    first = f"{below[0]} states" if below else "no size shown"
    first_test = f"{below_test[0]} states" if below_test else "no size shown"
    ratios = [c[2] / c[1] for c in curve if c[1] > 0]
    return [
        f"GLA with splitting (Tables 2-3, theta 0.001) on experiment 1's input vectors (x, y of the furthest target "
        f"in view; the mask (1000, 1000) when none), {samples} vectors gathered under random compass actions, "
        "1 robot, 10 targets.", "",
        "Seeds: training vectors from **tuning seed 1000**, test vectors from **tuning seed 1001** (no mission is "
        "scored here, so no evaluation seed is used).", "", *rows, "",
        "The seed does not define its distortion; we give the mean squared distance to the nearest code vector "
        "(what the GLA minimises) and the mean distance.",
        f"Where we match: the mean squared distortion first falls below 1000 at {first} on the training data "
        f"and at {first_test} on the test data (the seed: below 1000 for 256 states or more, on both), and it "
        "falls steadily with size. Test distortion follows training distortion, the test/training ratio "
        f"growing from {min(ratios):.2f} to {max(ratios):.1f} as the cells shrink towards the sampling noise "
        "of one training set.",
    ]


def fig12_body(*, levels, lengths, cell_means: dict, unv: dict, exp1: list, train_seeds, seeds: list[int], per: int,
               ticks: int, paper: dict) -> list[str]:
    """The .md of Figure 12: a row per size after the first trial count (its training-run means and their
    interval), then every trial count with 2048 - 64 paired over the training runs (deploy/_claims.py reads both)."""
    L0, small, big = lengths[0], levels[0], levels[-1]
    rows = ["| states | ours: mean (95% interval) | training-seed means | unvisited states (mean) | paper |",
            "|---|---|---|---|---|"]
    for n in levels:
        rows.append(f"| {n} | {fmt(cell_means[(n, L0)])} | {', '.join(f'{v:.3f}' for v in cell_means[(n, L0)])} "
                    f"| {unv[(n, L0)]:.0f}/{n} | {paper[n]} |")
    rows.append(f"| experiment 1, 16 states (shipped) | {fmt(exp1)} | - | - | about 59-60% |")
    rows += ["", f"Every trial count (the longer ones are later snapshots of the same training runs); {big} - {small} "
             f"is paired over the {len(train_seeds)} training runs (run i of both sizes is scored on the same "
             "evaluation seeds):", "",
             "| trials | " + " | ".join(f"{n} states" for n in levels) + f" | {big} - {small} | unvisited ({big}) |",
             "|---|" + "---|" * (len(levels) + 2)]
    for L in lengths:
        d = paired_difference(list(cell_means[(big, L)]), list(cell_means[(small, L)]))
        rows.append(f"| {L} | " + " | ".join(fmt(cell_means[(n, L)]) for n in levels)
                    + f" | {d['mean']:+.3f} [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}], {big} ahead in {d['wins']} "
                    f"of {d['seeds']} runs | {unv[(big, L)]:.0f}/{big} |")
    means = {n: interval(cell_means[(n, L0)])[0] for n in levels}
    top = max(levels, key=means.get)
    rising = all(means[b] >= means[a] - 0.01 for a, b in zip(levels, levels[1:]))
    longest = {n: interval(cell_means[(n, lengths[-1])])[0] for n in levels}
    vs = ", ".join(f"{n}: {means[n]:.3f} vs {paper[n].split()[1]}" for n in levels)
    return [
        "VQQL experiment 2: state = (x, y) of the nearest target, the furthest target and the nearest robot in "
        "view (6 attributes, masks when missing), ten robots learning one shared Q table, reward of eq. 4 at the "
        f"trial's end (targets in view minus 1 if a robot is in view), trials of 100 ticks ({', '.join(map(str, lengths))}"
        " of them), alpha 0.05, gamma 0.6, epsilon 0.1, the semi-Markov update. Unvisited states act randomly "
        f"(docs/controllers.md). Tested with 10 robots, {ticks} ticks, deploy/scenarios/cmommt-paper.toml. The seed "
        "does not say how many trials its experiment 2 ran; the first table is after "
        f"{L0}, experiment 1's longest.", "",
        f"Seeds: every size trained on **tuning seeds {train_seeds[0]}-{train_seeds[-1]}** (one codebook and Q "
        f"table each); training seed {train_seeds[0]}+i scored on **evaluation seeds {per}i+1 to {per}i+{per}**, so "
        f"the {len(train_seeds)} training runs cover evaluation seeds {seeds[0]}-{seeds[-1]}. Intervals: 95%, "
        f"Student t over the {len(train_seeds)} training-seed means, so they hold the spread between training runs "
        "as well as the evaluation noise.", "", *rows, "",
        f"Ours beside the seed's after {L0} trials: {vs}. "
        + ("Performance rises with the codebook size, as in the seed. " if rising else
           "Unlike the seed, performance does not rise steadily with the codebook size. ")
        + f"Our best codebook ({top} states) is {means[top] - interval(exp1)[0]:+.3f} against experiment 1's 16 "
        f"states (the seed: +0.05 at 2048). After {lengths[-1]} trials: "
        + ", ".join(f"{n}: {v:.3f}" for n, v in longest.items()) + ".",
        "Why not closer: the seed gives no robot or target speeds, no motion model and no exploration schedule; "
        "our larger codebooks leave many states unvisited (the tables), and an unvisited state acts at random.",
    ]
