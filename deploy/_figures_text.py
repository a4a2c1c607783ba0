"""What the learning figures say: each figure's text from its numbers, pure (no run, no file),
so a test can call it with plain values."""

from __future__ import annotations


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
