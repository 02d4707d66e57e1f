#!/usr/bin/env python3
"""An evaluation grid of SPIN run as Ray tasks: the same grid, seeds and rows as `spin-sa eval`.

    python examples/ray_eval.py --scenes toy,clutter --seeds 2 --likelihoods myopic --out out/ray
    python examples/ray_eval.py --address auto ...     # on a running Ray cluster

`spin_sa.eval_grid` lists the grid's episodes as plain dicts (the options and defaults of
`spin-sa eval`), each is one Ray task (`spin_sa.run_episode`, which releases the GIL), and
`spin_sa.write_eval` writes results.csv, summary.md and the figures as `spin-sa eval` does:
byte-identical to `spin-sa eval` with the same options, whatever order the tasks finish in.
On a cluster every node needs the spin_sa wheel and the scene and robot files at the paths
the specs name (`scene_file`).
"""

import argparse
import sys
import time

import ray
import spin_sa


@ray.remote
def run_episode(spec):
    """One episode (a Ray task): its row, as `spin-sa eval` gives it."""
    return spin_sa.run_episode(spec)


def names(text):
    return [n for n in text.split(",") if n] if text else None


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenes", help="bundled scene names or scene files, comma-separated "
                   "(default: spin-sa eval's)")
    p.add_argument("--methods", help="methods, comma-separated, or all (default: all)")
    p.add_argument("--operators", help="operator profiles, comma-separated, or all (default: all)")
    p.add_argument("--action-spaces", help="translation, se3 or native, comma-separated "
                   "(default: translation)")
    p.add_argument("--likelihoods", help="myopic, geodesic, javdani, comma-separated "
                   "(default: all three)")
    p.add_argument("--seeds", type=int, help="seeds per cell (default: 2)")
    p.add_argument("--backend", help="kinematic, dynamic or rapier (default: kinematic)")
    p.add_argument("--timeout", type=float, help="episode timeout in s (default: 30)")
    p.add_argument("--mapping", help="device mapping preset (default: spin)")
    p.add_argument("--params", help="a parameter file instead of the bundled params/spin.toml")
    p.add_argument("--randomize", type=int, help="random variants per scene (default: 0)")
    p.add_argument("--sweep", action="append", metavar="KEY=V1,V2,...",
                   help="a parameter sweep, as spin-sa eval --sweep (repeatable)")
    p.add_argument("--out", default="out/eval", help="output folder (default: out/eval)")
    p.add_argument("--address", help="a Ray cluster's address (default: start a local Ray)")
    p.add_argument("--num-cpus", type=int, help="CPUs of the local Ray (default: all)")
    a = p.parse_args(argv)

    specs = spin_sa.eval_grid(
        scenes=names(a.scenes), methods=names(a.methods), operators=names(a.operators),
        action_spaces=names(a.action_spaces), likelihoods=names(a.likelihoods),
        seeds=a.seeds, backend=a.backend, timeout=a.timeout, mapping=a.mapping,
        params=a.params, randomize=a.randomize, sweep=a.sweep)
    if a.address:
        ray.init(address=a.address)
    else:
        ray.init(num_cpus=a.num_cpus, include_dashboard=False)
    started = time.monotonic()
    pending = [run_episode.remote(s) for s in specs]
    rows = []
    while pending:
        done, pending = ray.wait(pending, num_returns=min(len(pending), 16))
        rows.extend(ray.get(done))
        print(f"\r{len(rows)}/{len(specs)} episodes", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    ray.shutdown()
    summary = spin_sa.write_eval(rows, a.out)
    print(summary)
    print(f"{len(rows)} episodes as Ray tasks in {time.monotonic() - started:.1f} s; "
          f"wrote results.csv, summary.md and the figures in {a.out}")


if __name__ == "__main__":
    main()
