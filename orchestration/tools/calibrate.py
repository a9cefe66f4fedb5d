"""``hsv-cosim calibrate``: fit the uncertain truth-model parameters to the thesis trims.

Prints the calibration record (JSON); ``--write`` stores it in the shipped
``hsv_components/data/calibration.json`` (:func:`~hsv_components.operating_points.calibration.calibrate`).
"""
from __future__ import annotations

import argparse
import json
import sys

from hsv_components.operating_points.calibration import calibrate, calibration_path
from hsv_components.physics.params import CALIBRATION_FILE


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Run the calibration; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The options ``--write``, ``--max-nfev``, ``--verbose`` (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0.
    """
    ap = argparse.ArgumentParser(prog="hsv-cosim calibrate",
                                 description="fit the uncertain truth-model parameters to the thesis trims")
    ap.add_argument("--write", action="store_true", help=f"store the result in hsv_components/data/{CALIBRATION_FILE}")
    ap.add_argument("--max-nfev", type=int, default=200)
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args(argv)
    res = calibrate(max_nfev=args.max_nfev, progress=_stderr if args.verbose else None)
    text = json.dumps(res, indent=2)
    print(text)
    if args.write:
        calibration_path().write_text(text + "\n")
        print(f"written: {calibration_path()}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
