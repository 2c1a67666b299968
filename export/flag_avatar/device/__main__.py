"""`python -m flag_avatar.device standing-rise | calibration-errors`: the constants of the body
calibration measured on a split of the dataset build: the standing eye rise HeightCalibration uses
(device/xr.py STANDING_EYE_RISE), and how far its height and ArmSpanCalibration's span miss
(HEIGHT_SIGMA, ARM_SPAN_SIGMA)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from flag_avatar.body.model import BodyModel
from flag_avatar.data.split import open_split
from flag_avatar.device.generator import calibration_errors, standing_eye_rise
from flag_avatar.device.xr import STANDING_EYE_RISE
from flag_avatar.paths import ROOT


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m flag_avatar.device", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    for name, about in (("standing-rise", "median standing viewer height less the rest eyes, per clip"),
                        ("calibration-errors", "what the calibrated height and the T-pose arm span miss")):
        cmd = sub.add_parser(name, help=about)
        cmd.add_argument("--data", type=Path, default=ROOT / ".cache" / "dataset")
        cmd.add_argument("--split", default="train")
        cmd.add_argument("--body", type=Path, default=ROOT / "public" / "models" / "body.bin")
        cmd.add_argument("--seed", type=int, default=0)
    sub.choices["calibration-errors"].add_argument(
        "--standing-eye-rise", type=float, default=STANDING_EYE_RISE, metavar="M",
        help="the height calibration's (device/xr.py STANDING_EYE_RISES)")
    args = ap.parse_args(argv)
    split, body = open_split(args.data, args.split), BodyModel.load(args.body)
    if args.command == "standing-rise":
        out = standing_eye_rise(split, body, args.seed)
    else:
        out = calibration_errors(split, body, args.seed, args.standing_eye_rise)
    print(json.dumps({"split": args.split, **out}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
