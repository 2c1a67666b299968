"""The AMASS protocols of the three-point papers: which files train and which test.

- `protocol1`: AvatarPoser's split of CMU, BMLrub (`BioMotionLab_NTroje`) and HDM05 (`MPI_HDM05`), its
  published per-subset train/test file lists (checked in under `lists/protocol1/`, see
  `lists/SOURCES.md`).
- `protocol2 --variant cross --test SUBSET`: AvatarPoser's cross-dataset test, training on two of those
  three subsets and testing on the third, each subset taken whole (its train and test lists together);
  the variants are data in `lists/protocol2/cross.json`.
- `protocol2 --variant agrol`: AGRoL's, training on twelve AMASS subsets and testing on Transitions and
  HumanEva, each subset whole: every `*poses*.npz` under the subset's folders, as the list generator in
  `lists/SOURCES.md` writes them. No file list of it is published in the sources we could read, so the
  subsets and that rule are the data (`lists/protocol2/agrol.json`) and the lists are made from the
  user's AMASS tree by it (or given with `--lists`).

A list names files relative to the AMASS root (`CMU/01/01_01_poses.npz`); the `shape.npz` entries
AvatarPoser's lists carry hold no motion and are skipped, as the papers' loaders skip them.
Validation, which our training needs and the protocols do not define, is every 20th training file
(sorted), taken out of training.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from flag_avatar.paths import display as _display

LISTS = Path(__file__).resolve().parent / "lists"
PROTOCOL1_SUBSETS = ("CMU", "BioMotionLab_NTroje", "MPI_HDM05")
_CROSS = json.loads((LISTS / "protocol2" / "cross.json").read_text())["variants"]
_AGROL = json.loads((LISTS / "protocol2" / "agrol.json").read_text())
AGROL_TRAIN: tuple[str, ...] = tuple(_AGROL["train"])
AGROL_TEST: tuple[str, ...] = tuple(_AGROL["test"])
VAL_EVERY = 20  # every 20th sorted training file validates


class ProtocolError(ValueError):
    """A protocol that cannot be put together; names what is missing or wrong."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


@dataclass(frozen=True)
class Protocol:
    name: str  # e.g. "protocol1", "protocol2-cross-CMU", "protocol2-agrol"
    train: tuple[str, ...]  # files relative to the AMASS root
    test: tuple[str, ...]
    val: tuple[str, ...]
    source: str  # where the lists come from, for the results page


def read_list(path: Path) -> list[str]:
    """The motion files a split list names (blank lines and `shape.npz` entries skipped)."""
    if not path.is_file():
        raise ProtocolError("lists", f"missing list file {path}")
    out = []
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        name = line.strip()
        if not name or name.endswith("shape.npz"):
            continue
        if name.startswith("/") or ".." in Path(name).parts:
            raise ProtocolError("lists", f"{path}:{lineno}: {name!r} is not relative to the AMASS root")
        out.append(name)
    return out


def subset_lists(subset: str, lists: Path = LISTS / "protocol1") -> dict[str, list[str]]:
    """A subset's train and test lists (`<lists>/<subset>/{train,test}_split.txt`)."""
    return {phase: read_list(lists / subset / f"{phase}_split.txt") for phase in ("train", "test")}


def scan_subset(amass: Path, subset: str) -> list[str]:
    """Every `*poses*.npz` in the subset's folders (one level down, as the AMASS archives unpack), sorted."""
    root = amass / subset
    if not root.is_dir():
        raise ProtocolError("amass", f"no folder {root} (download the subset's SMPL+H G archive)")
    files = sorted(p.relative_to(amass).as_posix() for p in root.glob("*/*.npz") if "poses" in p.name)
    if not files:
        raise ProtocolError("amass", f"no *poses*.npz under {root}/*/")
    return files


def _split_val(train: list[str]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    files = sorted(set(train))
    if len(files) < 2:
        raise ProtocolError("train", f"needs at least 2 training files, has {len(files)}")
    val = files[VAL_EVERY - 1 :: VAL_EVERY] or files[-1:]
    held = set(val)
    return tuple(f for f in files if f not in held), tuple(val)


def _protocol(name: str, train: list[str], test: list[str], source: str) -> Protocol:
    overlap = sorted(set(train) & set(test))
    if overlap:
        raise ProtocolError("lists", f"{len(overlap)} files are in both train and test, e.g. {overlap[0]}")
    if not test:
        raise ProtocolError("test", "no test files")
    tr, val = _split_val(train)
    return Protocol(name, tr, tuple(sorted(set(test))), val, source)


def protocol1(lists: Path = LISTS / "protocol1") -> Protocol:
    train: list[str] = []
    test: list[str] = []
    for subset in PROTOCOL1_SUBSETS:
        parts = subset_lists(subset, lists)
        train += parts["train"]
        test += parts["test"]
    own = lists.resolve() == (LISTS / "protocol1").resolve()
    source = f"AvatarPoser's split lists ({_display(lists)})" if own else f"lists from {_display(lists)}"
    return _protocol("protocol1", train, test, source)


def protocol2_cross(test_subset: str, lists: Path = LISTS / "protocol1") -> Protocol:
    if test_subset not in _CROSS:
        raise ProtocolError("test", f"must be one of {', '.join(_CROSS)}, got {test_subset!r}")
    variant = _CROSS[test_subset]
    whole = {s: [f for part in subset_lists(s, lists).values() for f in part] for s in PROTOCOL1_SUBSETS}
    train = [f for s in variant["train"] for f in whole[s]]
    test = [f for s in variant["test"] for f in whole[s]]
    return _protocol(f"protocol2-cross-{test_subset}", train, test,
                     f"{test_subset} held out whole, subsets as listed in {_display(lists)}")


def protocol2_agrol(amass: Path, lists: Path | None = None) -> Protocol:
    """From the user's lists (`<lists>/<subset>/{train,test}_split.txt`, AGRoL's layout) when given,
    else by scanning the AMASS tree."""
    if lists is not None:
        train = [f for s in AGROL_TRAIN for f in read_list(lists / s / "train_split.txt")]
        test = [f for s in AGROL_TEST for f in read_list(lists / s / "test_split.txt")]
        return _protocol("protocol2-agrol", train, test, f"lists from {_display(lists)}")
    train = [f for s in AGROL_TRAIN for f in scan_subset(amass, s)]
    test = [f for s in AGROL_TEST for f in scan_subset(amass, s)]
    return _protocol("protocol2-agrol", train, test, "every *poses*.npz of the subsets in the AMASS tree")


def resolve(amass: Path, files: tuple[str, ...], field: str) -> list[Path]:
    """The files under the AMASS root; every missing one is reported (the first few by name)."""
    paths = [amass / f for f in files]
    missing = [f for f, p in zip(files, paths, strict=True) if not p.is_file()]
    if missing:
        shown = ", ".join(missing[:3])
        more = " ..." if len(missing) > 3 else ""
        raise ProtocolError(field, f"{len(missing)} of {len(files)} listed files are not under {amass}: "
                                   f"{shown}{more}")
    return paths
