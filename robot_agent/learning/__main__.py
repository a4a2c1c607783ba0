"""python -m robot_agent.learning train lazyq|vqql --out FILE [--seed S] ...
                                  eval lazyq|vqql [--policy FILE] [--seeds N]

`swarm train` (deploy/_train.py) is the user-facing command with progress bars;
this module is the dependency-free fallback. Both default to the seed's algorithms."""

from __future__ import annotations

import argparse
import json
import sys

from ._controllers import make_lazyq, make_vqql
from ._evaluate import RandomWalk, evaluate
from ._train import VqqlConfig, train_lazyq, train_vqql


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m robot_agent.learning")
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train a policy and write it to --out")
    t.add_argument("kind", choices=("lazyq", "vqql"))
    t.add_argument("--out", required=True, help="policy file to write (.npz)")
    t.add_argument("--seed", type=int, default=1000, help="training seed (a tuning seed, 1000-1099)")
    t.add_argument("--memory-size", type=int, default=900, help="lazyq: situation-action pairs (paper: 100-900)")
    t.add_argument("--neighbours", type=int, default=8, help="lazyq: n similar situations of the matcher")
    t.add_argument("--bound-neighbours", type=int, help="lazyq: size of the set a lower bound is taken over (default n)")
    t.add_argument("--runs", type=int, default=1, help="lazyq option: exploration runs pooled (1 = the seed's single run)")
    t.add_argument("--run-ticks", type=int, default=None, help="lazyq option: ticks per pooled exploration run")
    t.add_argument("--event-share", type=float, default=-1.0,
                   help="lazyq option: at most this share of the memory each for gains and losses; negative = off")
    t.add_argument("--utility", choices=("reinforcement", "return"), default="reinforcement",
                   help="lazyq: U = the paper's +1/-1/0, or its discounted return along the run")
    t.add_argument("--experiment", type=int, choices=(1, 2), default=1,
                   help="vqql: 1 = 2 attributes, 1 robot; 2 = 6 attributes, 10 robots, eq. 4 reward")
    t.add_argument("--levels", type=int, help="vqql: codebook size (default 16 / 2048)")
    t.add_argument("--trials", type=int, help="vqql: learning trials of 100 ticks")
    t.add_argument("--batch", type=int, help="vqql: worlds run side by side")
    t.add_argument("--samples", type=int, help="vqql: GLA training vectors")
    t.add_argument("--epsilon", type=float, help="vqql: exploration probability")
    e = sub.add_parser("eval", help="score a controller in the training world (10 robots, 10 targets)")
    e.add_argument("kind", choices=("lazyq", "vqql", "random-walk"))
    e.add_argument("--policy", default="")
    e.add_argument("--seeds", type=int, default=3)
    e.add_argument("--ticks", type=int, default=1000)
    e.add_argument("--blind", choices=("stay", "wander"))
    a = p.parse_args(argv)
    if a.command == "train":
        if a.kind == "lazyq":
            info = train_lazyq(a.out, a.memory_size, a.seed, a.neighbours, runs=a.runs, run_ticks=a.run_ticks,
                               event_share=None if a.event_share < 0 else a.event_share, utility=a.utility,
                               bound_neighbours=a.bound_neighbours)
        else:
            cfg = VqqlConfig.experiment(a.experiment, levels=a.levels, trials=a.trials, batch=a.batch,
                                        samples=a.samples, epsilon=a.epsilon)
            info = train_vqql(a.out, cfg, a.seed)
        print(json.dumps(info))
        return 0
    params = {"blind": a.blind} if a.blind else {}
    if a.kind == "lazyq":
        def make():
            return make_lazyq(params, a.policy)
    elif a.kind == "vqql":
        def make():
            return make_vqql(params, a.policy)
    else:
        make = RandomWalk
    scores = [evaluate(make, seed, ticks=a.ticks) for seed in range(a.seeds)]
    print(json.dumps({"controller": a.kind, "policy": a.policy, "scores": scores,
                      "mean": sum(scores) / len(scores)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
