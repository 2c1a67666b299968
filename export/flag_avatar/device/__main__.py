"""`python -m flag_avatar.device standing-rise`: the standing eye rise HeightCalibration uses
(device/xr.py STANDING_EYE_RISE), measured on a split of the dataset build."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from flag_avatar.body.model import BodyModel
from flag_avatar.data.split import open_split
from flag_avatar.device.generator import standing_eye_rise
from flag_avatar.paths import ROOT


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m flag_avatar.device", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    rise = sub.add_parser("standing-rise", help="median standing viewer height less the rest eyes, per clip")
    rise.add_argument("--data", type=Path, default=ROOT / ".cache" / "dataset")
    rise.add_argument("--split", default="train")
    rise.add_argument("--body", type=Path, default=ROOT / "public" / "models" / "body.bin")
    rise.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    out = standing_eye_rise(open_split(args.data, args.split), BodyModel.load(args.body), args.seed)
    print(json.dumps({"split": args.split, **out}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
