"""``hsv-cosim cdm-fit`` and ``hsv-cosim cdm-validate``: the CDM's fit and its validation.

``cdm-fit`` fits the control design model to the truth model and prints the record (JSON),
``--write`` stores it in the shipped ``hsv_components/data/cdm_coefficients.json``;
``cdm-validate`` prints thesis Table 2.4 (``--json``: the whole record).
"""
from __future__ import annotations

import argparse
import json
import sys

from hsv_components.design_model.cdm_fit import DEFAULT_SAMPLES, cdm_path, fit_truth_model_cdm, validate


def print_table(res: dict) -> None:
    """Print a :func:`~hsv_components.design_model.cdm_fit.validate` record as thesis Table 2.4.

    Parameters
    ----------
    res : dict
        The validation record.
    """
    print(f"Table 2.4 (thesis): average state derivatives at {res['n_trims']} truth-model trims")
    rng = res.get("sampled_altitude_range")
    if rng is not None:
        print(f"  trims sampled at {rng['lowest_altitude_ft']:,.0f}-{rng['highest_altitude_ft']:,.0f} ft,"
              f" not up to 135,000 ft: {rng['why']}")
        for b in res["altitude_bands"]:
            print(f"    M {b['mach']:5.2f}: {b['lowest_altitude_ft']:9,.0f}-{b['highest_altitude_ft']:9,.0f} ft"
                  f" (above: {b['limit_above'] or 'the Table 2.2 limit'})")
    print(f"  {'state derivative':22s} {'TM':>12s} {'CDM':>12s}   {'mean |CDM|':>12s} {'max |CDM|':>12s}")
    for name, row in res["table_2_4"].items():
        print(f"  {name:22s} {row['tm_mean']:12.5g} {row['cdm_mean']:12.5g}   "
              f"{row['cdm_mean_abs']:12.5g} {row['cdm_max_abs']:12.5g}")


def main(argv: list[str] | None = None) -> int:
    """``cdm-fit``: fit the CDM; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The options ``--write``, ``--samples`` (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0.
    """
    ap = argparse.ArgumentParser(prog="hsv-cosim cdm-fit")
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--samples", type=int, default=DEFAULT_SAMPLES)
    args = ap.parse_args(argv)
    _, rec = fit_truth_model_cdm(n=args.samples)
    text = json.dumps(rec, indent=2)
    for name, r in rec["fit_report"].items():
        print(f"{name:16s} R2 {r['r2']:.6f}  rms {r['rms']:.4g}  max {r['max_abs']:.4g}", file=sys.stderr)
    if args.write:
        cdm_path().write_text(text + "\n")
        print(f"written: {cdm_path()}", file=sys.stderr)
    else:
        print(text)
    return 0


def validate_main(argv: list[str] | None = None) -> int:
    """``cdm-validate``: thesis Table 2.4 of the fitted CDM; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The options ``--json`` (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0.
    """
    ap = argparse.ArgumentParser(prog="hsv-cosim cdm-validate")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    res = validate()
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print_table(res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
