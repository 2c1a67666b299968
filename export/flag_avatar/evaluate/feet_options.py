"""Planting options scored on a split: a set's z = mu_H decodes planted with each set of FeetOptions,
beside the same decodes free (the evaluation's flag_temporal_planted row, or with --per-frame its
flag_mu_planted row, on any split and options). The library's defaults were chosen on val with both:

    python -m flag_avatar.evaluate.feet_options --split val --try "" "contact_on=0.6,contact_off=0.4"
    python -m flag_avatar.evaluate.feet_options --split val --per-frame --checkpoint export/weights/flag.pt \
        --try "" "contact_on=0.6,contact_off=0.4"
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import torch

from flag_avatar.body.kinematics import Kinematics
from flag_avatar.body.load import load_body
from flag_avatar.data.split import open_split
from flag_avatar.evaluate import methods, planted
from flag_avatar.evaluate.temporal import predict_flag_temporal
from flag_avatar.feet.contacts import ContactNet, load_contacts, predict_contacts
from flag_avatar.feet.decode import stream_inputs
from flag_avatar.feet.plant import FEET_DEFAULTS, FeetOptions, PlantSkeleton, plant_clips
from flag_avatar.model.flag import FlagModel as TemporalFlag
from flag_avatar.model.surface import load_flag
from flag_avatar.paths import ROOT, sha256_file

CACHE = ROOT / ".cache" / "feet-options"
COLUMNS = ("mpjpe_full_cm", "jitter", "foot_skating_cm_s", "foot_float_cm", "floor_penetration_cm")


def parse_options(text: str) -> FeetOptions:
    """'contact_on=0.5,max_slip=0.15' (FeetOptions fields, the rest at their defaults); '' the defaults."""
    names = {f.name for f in fields(FeetOptions)}
    values: dict[str, float] = {}
    for item in filter(None, (x.strip() for x in text.split(","))):
        key, _, value = item.partition("=")
        if key not in names:
            raise ValueError(f"{item!r}: unknown option {key!r} (one of {', '.join(sorted(names))})")
        try:
            values[key] = float(value)
        except ValueError:
            raise ValueError(f"{item!r}: expected {key}=<number>") from None
    return replace(FEET_DEFAULTS, **values)


def score_options(body: Kinematics, data: Path, split_name: str, checkpoint: Path, net: ContactNet,
                  variants: Sequence[FeetOptions], log: Callable[[str], None] = print,
                  per_frame: bool = False) -> list[dict]:
    """One row per variant (and a first row 'free'): the COLUMNS, and the MPJPE's difference to free.
    `checkpoint` is a temporal set's, or with `per_frame` a per-frame set's."""
    split = open_split(data, split_name)
    key = hashlib.sha256(f"{sha256_file(checkpoint)}:{sha256_file(split.path)}".encode()).hexdigest()[:16]
    cache = CACHE / f"{split_name}-{checkpoint.stem}-{key}.pt"
    if cache.is_file():
        pose = torch.load(cache, weights_only=True)
    else:
        log(f"decoding {split_name} with {checkpoint.name} (cached in {cache.parent.name}/)")
        if per_frame:
            pose = methods.predict_flag_mu(load_flag(checkpoint), split).pose
        else:
            model = TemporalFlag.load(checkpoint)
            pose = predict_flag_temporal(model, split, split, np.arange(len(split))).pose
        cache.parent.mkdir(parents=True, exist_ok=True)
        torch.save(pose, cache)
    t, floor, restart = stream_inputs(split)
    bodies = planted.world_bodies(body, split, pose)
    contacts = torch.from_numpy(predict_contacts(net, bodies["joints"].float().numpy(), t, floor, restart))
    free, _ = methods.score_with_frames(body, split, pose)
    rows = [{"options": "free", **{c: free[c] for c in COLUMNS}}]
    skeleton = PlantSkeleton.of(body)
    for o in variants:
        t0 = time.perf_counter()
        out = plant_clips(skeleton, np.cumsum(restart), split.betas.double(), bodies["pose"],
                          bodies["world_pose"], bodies["translation"], torch.from_numpy(t), bodies["head"],
                          torch.from_numpy(floor).double(), contacts.double(), o)
        row, _ = methods.score_with_frames(body, split, out.pose.float(), world=out.joints.float())
        changed = {f.name: getattr(o, f.name) for f in fields(o)
                   if getattr(o, f.name) != getattr(FEET_DEFAULTS, f.name)}
        rows.append({"options": changed or "defaults", **{c: row[c] for c in COLUMNS},
                     "mpjpe_cost_cm": row["mpjpe_full_cm"] - free["mpjpe_full_cm"]})
        log(f"{rows[-1]} ({time.perf_counter() - t0:.0f} s)")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m flag_avatar.evaluate.feet_options",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=ROOT / ".cache" / "dataset")
    ap.add_argument("--body", type=Path, default=ROOT / "public" / "models" / "body.bin")
    ap.add_argument("--split", default="val")
    ap.add_argument("--checkpoint", type=Path, default=ROOT / "export" / "weights" / "flag-temporal.pt")
    ap.add_argument("--per-frame", action="store_true",
                    help="the checkpoint is a per-frame set's (the flag_mu_planted row)")
    ap.add_argument("--contacts", type=Path, default=ROOT / "export" / "weights" / "contacts.pt")
    ap.add_argument("--try", dest="variants", nargs="+", default=[""],
                    help="FeetOptions per variant, 'name=value,...' ('' the defaults)")
    args = ap.parse_args(argv)
    try:
        variants = [parse_options(v) for v in args.variants]
    except ValueError as e:
        ap.error(str(e))
    rows = score_options(load_body(args.body), args.data, args.split, args.checkpoint,
                         load_contacts(args.contacts), variants, log=lambda m: print(m, flush=True),
                         per_frame=args.per_frame)
    print(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
