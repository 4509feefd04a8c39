"""Reproduce the paper on its LTI plants: figures, results.json and summary.md.

Thin entry point of :func:`adrc_mj.studies.paper.main` (the CLI equivalent is
``adrc-mj paper --out DIR``)::

    python scripts/reproduce_paper.py --out out/paper [--grid reduced]
"""

from __future__ import annotations

import argparse
import sys

from adrc_mj.studies import paper


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/paper", help="output directory")
    parser.add_argument("--grid", choices=sorted(paper.GRIDS), default="full",
                        help="full: the paper's sweeps and a fine stability map; reduced: a "
                        "quick smoke run")
    args = parser.parse_args(argv)
    results = paper.main(args.out, grid=args.grid, progress=print)
    verdicts = [c["verdict"] for c in results["claims"]]
    print(f"{len(verdicts)} claims: " + ", ".join(
        f"{verdicts.count(v)} {v}" for v in (paper.HOLDS, paper.PARTLY, paper.FAILS)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
