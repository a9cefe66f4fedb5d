"""``python -m orchestration.tools.choking_limit [--write]``: refit the thermal-choking boundary.

Fits :func:`~hsv_components.operating_points.engine_limits.fit_choking_limit` to the truth model,
prints its errors (stderr) and the record (JSON); ``--write`` stores it in the shipped
``hsv_components/data/choking_limit.json``.
"""
from __future__ import annotations

import argparse
import json
import sys

from hsv_components.operating_points.engine_limits import (CHOKING_LIMIT_FILE, DEFAULT_MARGIN, DEFAULT_SAMPLES,
                                                           DEFAULT_SEED, choking_limit_path, fit_choking_limit)


def main(argv: list[str] | None = None) -> int:
    """Run the fit; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The options ``--write``, ``--samples``, ``--seed``, ``--margin`` (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0.
    """
    ap = argparse.ArgumentParser(prog="python -m orchestration.tools.choking_limit",
                                 description="fit the thermal-choking boundary to the truth model")
    ap.add_argument("--write", action="store_true", help=f"write hsv_components/data/{CHOKING_LIMIT_FILE}")
    ap.add_argument("--samples", type=int, default=DEFAULT_SAMPLES)
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--margin", type=float, default=DEFAULT_MARGIN)
    args = ap.parse_args(argv)
    rec = fit_choking_limit(n=args.samples, seed=args.seed, margin=args.margin)
    text = json.dumps(rec, indent=2)
    fe = rec["fit_errors"]
    for part in ("fit", "validation"):
        e = fe[part]
        print(f"{part:10s} n={e['n']:5d} rel. error eta given [{e['eta_given_min']:+.2e},"
              f" {e['eta_given_max']:+.2e}]  worst-case eta [{e['worst_case_eta_min']:+.2e},"
              f" {e['worst_case_eta_max']:+.2e}]", file=sys.stderr)
    print(f"allowance {fe['allowance']:.3e}  margin {rec['margin']}  wall {rec['generated']['wall_time_s']:.1f} s",
          file=sys.stderr)
    if args.write:
        choking_limit_path().write_text(text + "\n")
        print(f"written: {choking_limit_path()}", file=sys.stderr)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
