"""python -m theodolite.dev.reliability [--campaign NAME] [--seed N] [--scale full|small|one]"""

from __future__ import annotations

import argparse
import sys
import time
import traceback

from theodolite.dev.reliability import report
from theodolite.dev.reliability.registry import SCALES, CampaignResult, Case, campaigns
from theodolite.errors import TheodoliteError


def parser(names: list[str]) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m theodolite.dev.reliability",
        description="Run the reliability campaigns (docs/reliability.md): one table per "
        "campaign (cases run, failures, the worst case with its seed and input), then one "
        "machine-readable line 'reliability: cases=N failures=N ...'. Exit status 1 when any "
        "case failed.",
    )
    p.add_argument(
        "--campaign",
        action="append",
        metavar="NAME",
        help=f"run only this campaign (repeatable): {', '.join(names)}; default: all",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=1,
        help="case i of a campaign runs from seed SEED+i (default %(default)s)",
    )
    p.add_argument(
        "--scale",
        choices=SCALES,
        default="full",
        help="full: the issue's targets; small: seconds per campaign (make test); one: only "
        "the case of --seed, to replay it (default %(default)s)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    known = campaigns()
    names = [c.name for c in known]
    args = parser(names).parse_args(argv)
    unknown = sorted(set(args.campaign or ()) - set(names))
    if unknown:
        print(
            f"error: no campaign {', '.join(unknown)}: choose from {', '.join(names)}",
            file=sys.stderr,
        )
        return 2
    chosen = [c for c in known if not args.campaign or c.name in args.campaign]
    results: list[CampaignResult] = []
    for c in chosen:
        start = time.monotonic()
        try:
            result = c.run(args.seed, args.scale)
        except TheodoliteError as exc:
            result = CampaignResult()
            result.record(Case(args.seed, "campaign setup", f"error: {exc}"), failed=True)
        except Exception as exc:  # a campaign's own bug: count it, show it, go on
            traceback.print_exc()
            result = CampaignResult()
            result.record(Case(args.seed, "campaign", f"raised {exc!r}"), failed=True)
        results.append(result)
        print(report.table(c, result, time.monotonic() - start), flush=True)
        print(flush=True)
    print(report.last_line(results), flush=True)
    return 1 if any(r.failures for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
