"""ASF/AMC reader on small hand-written files: units, channel orders, axes, the BVH equivalence, and
every malformed-input error."""

import tarfile
from pathlib import Path

import numpy as np
import pytest
from flag_avatar.data.amc import (
    AcclaimError,
    euler_matrix,
    fps_from_name,
    iter_amc_source,
    parse_amc,
    parse_asf,
    read_amc,
    read_asf,
)
from flag_avatar.data.bvh import parse_bvh, read_bvh
from flag_avatar.data.fk import forward_kinematics
from scipy.spatial.transform import Rotation

AMC = Path(__file__).resolve().parents[1] / "fixtures" / "amc"
ASF_TEXT = (AMC / "test.asf").read_bytes().decode("latin-1")
AMC_TEXT = (AMC / "test.amc").read_bytes().decode("latin-1")


def _num(x) -> str:
    return repr(float(x))


def positions(clip):
    pose = forward_kinematics(clip)
    return {n: pose.positions[:, i] for i, n in enumerate(pose.names)}


def test_skeleton_units_and_latin1(tmp_path):
    asf = read_asf(AMC / "test.asf")  # CRLF, Latin-1 bytes in comments and documentation
    sk = asf.skeleton
    assert sk.names == ("root", "chest", "arm", "arm/end", "hipbone", "leg", "leg/end")
    assert list(sk.parents) == [-1, 0, 1, 2, 0, 4, 5]
    # `length 2.54`: file lengths are centimetres (inches times 2.54); the skeleton is in metres.
    np.testing.assert_allclose(sk.offsets[0], [0, 0.9, 0])
    assert asf.length_to_metres == pytest.approx(0.01)
    # Channels list the rotations outermost first: dof "rx ry" is applied x first, R = Ry Rx.
    assert sk.channels[0] == ("Xposition", "Yposition", "Zposition", "Yrotation", "Xrotation", "Zrotation")
    assert sk.channels[1] == ("Yrotation", "Xrotation")
    assert sk.channels[4] == ()  # a bone without dof
    clip = read_amc(AMC / "test.amc", asf)
    assert clip.num_frames == 5 and clip.fps == pytest.approx(120.0)
    half = parse_asf(ASF_TEXT.replace("length 2.54", "length 0.45"))
    np.testing.assert_allclose(half.skeleton.offsets[0], [0, 90 * 0.0254 / 0.45, 0])


def test_fk_matches_hand_computed_positions():
    p = positions(read_amc(AMC / "test.amc", read_asf(AMC / "test.asf")))
    # Frame 1: rest pose (the root's orientation does not move it).
    np.testing.assert_allclose(p["arm/end"][0], [0.4, 1.4, 0], atol=1e-12)
    np.testing.assert_allclose(p["leg/end"][0], [0.1, 0.1, 0], atol=1e-12)
    # Frame 2: chest rx 90 about its axis frame Rz(90): a turn about world Y, the arm points -Z.
    np.testing.assert_allclose(p["arm/end"][1], [0, 1.4, -0.4], atol=1e-12)
    # Frame 3: root RX 90 in its orientation frame Ry(90): a turn about world -Z.
    np.testing.assert_allclose(p["arm"][2], [0.5, 0.9, 0], atol=1e-12)
    np.testing.assert_allclose(p["arm/end"][2], [0.5, 0.5, 0], atol=1e-12)
    np.testing.assert_allclose(p["leg/end"][2], [-0.8, 0.8, 0], atol=1e-12)
    # Frame 4: bones listed in another order; root moved by (1, 2, 3) cm; leg dof "rz ry rx" with
    # axis "90 0 0 ZYX" (Rz(90)): rz acts first, then rx (about world Y).
    np.testing.assert_allclose(p["root"][3], [0.01, 0.92, 0.03], atol=1e-12)
    np.testing.assert_allclose(p["leg/end"][3], [0.11, 0.92, -0.77], atol=1e-12)
    # Frame 5: chest rx 90 then ry 90 (about world Y, then about world -X).
    np.testing.assert_allclose(p["arm"][4], [0, 0.9, -0.5], atol=1e-12)
    np.testing.assert_allclose(p["arm/end"][4], [0, 0.5, -0.5], atol=1e-12)


def test_amc_matches_a_bvh_of_the_same_motion():
    amc = positions(read_amc(AMC / "test.amc", read_asf(AMC / "test.asf")))
    bvh = positions(read_bvh(AMC / "test.bvh"))  # centimetres, rest frames aligned with the world
    assert set(amc) == set(bvh)
    for name in amc:
        np.testing.assert_allclose(amc[name], bvh[name] * 0.01, atol=1e-6, err_msg=name)


def test_radians_declared_by_the_amc_or_the_asf():
    asf = parse_asf(ASF_TEXT)
    ref = positions(parse_amc(AMC_TEXT, asf))
    rad_lines = []
    for line in AMC_TEXT.splitlines():
        toks = line.split()
        if toks and toks[0] in ("chest", "arm", "leg"):
            line = " ".join([toks[0]] + [_num(np.radians(float(t))) for t in toks[1:]])
        elif toks and toks[0] == "root":
            line = " ".join(toks[:4] + [_num(np.radians(float(t))) for t in toks[4:]])
        rad_lines.append(line)
    rad_amc = "\n".join(rad_lines)
    by_amc = positions(parse_amc(rad_amc.replace(":DEGREES", ":RADIANS"), asf))
    rad_asf = ASF_TEXT.replace("angle deg", "angle rad").replace(
        "orientation 0 90 0", f"orientation 0 {np.pi / 2!r} 0"
    )
    rad_asf = rad_asf.replace("axis 0 0 90 XYZ", f"axis 0 0 {np.pi / 2!r} XYZ")
    rad_asf = rad_asf.replace("axis 90 0 0 ZYX", f"axis {np.pi / 2!r} 0 0 ZYX")
    by_asf = positions(parse_amc(rad_amc.replace(":DEGREES\n", ""), parse_asf(rad_asf)))
    for name in ref:
        np.testing.assert_allclose(by_amc[name], ref[name], atol=1e-12)
        np.testing.assert_allclose(by_asf[name], ref[name], atol=1e-12)


def _random_pair(rng: np.random.Generator) -> tuple[str, str, str, int]:
    """An ASF/AMC pair with random axes, Euler orders and dof orders, and the same motion as a BVH
    with world-aligned rest frames (local rotation C M C^-1, decomposed by scipy)."""
    orders = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
    bones = [("a", "root"), ("b", "a"), ("c", "b"), ("d", "root"), ("e", "d")]
    frames = 6
    spec = {}
    for name, _ in bones:
        dof = list(rng.permutation(["rx", "ry", "rz"])[: rng.integers(1, 4)])
        direction = rng.normal(size=3)
        spec[name] = {"dof": dof, "dir": direction / np.linalg.norm(direction), "length": rng.uniform(5, 20),
                      "axis": rng.uniform(-180, 180, 3), "order": orders[rng.integers(6)],
                      "values": rng.uniform(-170, 170, (frames, len(dof)))}
    root_order = ["TX", "TY", "TZ"] + list(rng.permutation(["RX", "RY", "RZ"]))
    root_orient, root_axis = rng.uniform(-180, 180, 3), orders[rng.integers(6)]
    root_vals = np.concatenate([rng.uniform(-20, 20, (frames, 3)), rng.uniform(-170, 170, (frames, 3))], 1)
    asf = [":units", "  length 0.45", "  angle deg", ":root", f"  order {' '.join(root_order)}",
           f"  axis {root_axis}", "  position 1 2 3", f"  orientation {' '.join(map(_num, root_orient))}",
           ":bonedata"]
    for name, _ in bones:
        s = spec[name]
        asf += ["  begin", f"    name {name}", f"    direction {' '.join(map(_num, s['dir']))}",
                f"    length {s['length']!r}", f"    axis {' '.join(map(_num, s['axis']))} {s['order']}",
                f"    dof {' '.join(s['dof'])}", "  end"]
    asf += [":hierarchy", "  begin", "    root a d", "    a b", "    b c", "    d e", "  end"]
    amc = [":FULLY-SPECIFIED", ":DEGREES"]
    for f in range(frames):
        amc.append(str(f + 1))
        amc.append("root " + " ".join(map(_num, root_vals[f])))
        amc += [f"{n} " + " ".join(map(_num, spec[n]["values"][f])) for n, _ in bones]

    def axis_frame(angles, order):
        return euler_matrix(np.radians(angles), order)

    def dof_rotation(names, values):  # applied in listed order
        R = np.eye(3)
        for n, v in zip(names, values, strict=True):
            R = Rotation.from_euler(n[-1].lower(), v, degrees=True).as_matrix() @ R
        return R

    unit = 0.0254 / 0.45
    Cr = axis_frame(root_orient, root_axis)
    rows = []
    for f in range(frames):
        rot_names = [t for t in root_order if t.startswith("R")]
        rvals = [root_vals[f, root_order.index(t)] for t in rot_names]
        local = {"root": Cr @ dof_rotation(rot_names, rvals) @ Cr.T}
        for name, _ in bones:
            s = spec[name]
            Cb = axis_frame(s["axis"], s["order"])
            local[name] = Cb @ dof_rotation(s["dof"], s["values"][f]) @ Cb.T
        row = list((np.array([1, 2, 3]) + root_vals[f, :3]) * unit)
        for name in ["root"] + [n for n, _ in bones]:
            row += list(Rotation.from_matrix(local[name]).as_euler("ZYX", degrees=True))
        rows.append(" ".join(map(_num, row)))
    ends = {n: spec[n]["dir"] * spec[n]["length"] * unit for n, _ in bones}

    def joint(name, parent, depth):
        pad = "  " * depth
        off = np.zeros(3) if parent == "root" else ends[parent]
        out = [f"{pad}JOINT {name}", f"{pad}{{", f"{pad}  OFFSET {' '.join(map(_num, off))}",
               f"{pad}  CHANNELS 3 Zrotation Yrotation Xrotation"]
        kids = [n for n, p in bones if p == name]
        for k in kids:
            out += joint(k, name, depth + 1)
        if not kids:
            out += [f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {' '.join(map(_num, ends[name]))}",
                    f"{pad}  }}"]
        return out + [f"{pad}}}"]

    bvh = ["HIERARCHY", "ROOT root", "{", "  OFFSET 0 0 0",
           "  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"]
    bvh += joint("a", "root", 1) + joint("d", "root", 1)
    bvh += ["}", "MOTION", f"Frames: {frames}", "Frame Time: 0.008333333333333333"] + rows
    return "\n".join(asf), "\n".join(amc), "\n".join(bvh), frames


@pytest.mark.parametrize("seed", range(5))
def test_random_axes_and_orders_match_the_bvh_conversion(seed):
    asf, amc, bvh, frames = _random_pair(np.random.default_rng(seed))
    a = positions(parse_amc(amc, parse_asf(asf)))
    b = positions(parse_bvh(bvh))
    assert set(a) == set(b) and a["root"].shape == (frames, 3)
    for name in a:
        np.testing.assert_allclose(a[name], b[name], atol=1e-6, err_msg=name)


def test_fps_from_hdm05_names():
    assert fps_from_name("hdm05/bd/HDM_bd_squat1Reps_001_120.amc") == 120.0
    assert fps_from_name("hdm05/bd/HDM_bd_squat1Reps_001_60") == 60.0
    assert fps_from_name("walk.amc") == 120.0


AMC_LINES = AMC_TEXT.splitlines()
ASF_LINES = ASF_TEXT.splitlines()


def amc_line(text: str) -> int:
    return AMC_LINES.index(text) + 1


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("\n".join(AMC_LINES[:-2]), len(AMC_LINES) - 1, "truncated frame 5 lacks bone(s) arm, leg"),
        (
            AMC_TEXT.replace("chest 90 0", "chest 90"),
            amc_line("chest 90 0"),
            "'chest' has 1 values, expected 2",
        ),
        (AMC_TEXT.replace("chest 90 0", "chest 90 0 0"), amc_line("chest 90 0"), "has 3 values, expected 2"),
        (AMC_TEXT.replace("chest 90 0", "chset 90 0"), amc_line("chest 90 0"), "unknown bone 'chset'"),
        (AMC_TEXT.replace("chest 90 0", "hipbone 90 0"), amc_line("chest 90 0"), "'hipbone' has no dof"),
        (
            AMC_TEXT.replace("chest 90 0", "chest 9O 0"),
            amc_line("chest 90 0"),
            "non-numeric value in bone 'chest'",
        ),
        (AMC_TEXT.replace("chest 90 0", "chest nan 0"), amc_line("chest 90 0"), "non-finite value"),
        (
            AMC_TEXT.replace("leg 90 0 90\narm 0", "leg 90 0 90\nleg 0 0 0"),
            amc_line("leg 90 0 90") + 1,
            "'leg' twice in frame 4",
        ),
        (AMC_TEXT.replace("\n3\n", "\n4\n", 1), amc_line("3"), "frame 4 follows frame 2"),
        (
            AMC_TEXT.replace("arm 0\nleg 0 0 0\n2\n", "arm 0\n2\n", 1),
            amc_line("1"),
            "frame 1 lacks bone(s) leg",
        ),
        (AMC_TEXT.replace(":DEGREES", ":DEGREES\nroot 0 0 0 0 0 0"), 4, "expected a frame number"),
        (AMC_TEXT.replace(":DEGREES", ":DEGREEZ"), 3, "unknown keyword"),
        (":FULLY-SPECIFIED\n:DEGREES\n", 2, "no frames"),
    ],
)
def test_malformed_amc_names_file_and_line(text, line, words):
    with pytest.raises(AcclaimError) as err:
        parse_amc(text, parse_asf(ASF_TEXT, "test.asf"), file="bad.amc")
    assert err.value.file == "bad.amc"
    assert err.value.line == line, str(err.value)
    assert words in str(err.value)
    assert str(err.value).startswith(f"bad.amc:{line}: ")


def asf_line(text: str) -> int:
    return next(i for i, s in enumerate(ASF_LINES, 1) if s.strip() == text)


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ("dof rz ry rx", "dof rz ry rw", "unknown dof 'rw'"),
        ("dof rz ry rx", "dof rz tx", "translation dof 'tx'"),
        ("direction 0 -1 0", "direction 0 -1", "direction needs 3 numbers"),
        ("direction 0 -1 0", "direction 0 -l 0", "non-numeric value in direction"),
        ("direction 0 -1 0", "direction 0 0 0", "zero vector"),
        ("axis 90 0 0 ZYX", "axis 90 0 0 ZYY", "permutation of XYZ"),
        ("axis 90 0 0 ZYX", "axis 90 0 ZYX", "axis needs 3 angles"),
        ("length 2.54", "length 0", "must be positive"),
        ("angle deg", "angle grad", "'deg' or 'rad'"),
        ("order TX TY TZ RZ RX RY", "order TX TY TZ RZ RX RX", "bad root order"),
        ("chest arm", "chest arms", "unknown bone 'arms' in ':hierarchy'"),
        ("hipbone leg", "hipbone leg arm", "'arm' already has parent 'chest'"),
        ("name arm", "name chest", "duplicate bone name 'chest'"),
        (":bonedata", ":bonedatum", "unknown section ':bonedatum'"),
    ],
)
def test_malformed_asf_names_file_and_line(old, new, words):
    text = ASF_TEXT.replace(old, new, 1)
    line = asf_line(old)
    with pytest.raises(AcclaimError) as err:
        parse_asf(text, file="bad.asf")
    assert err.value.file == "bad.asf"
    assert err.value.line == line, str(err.value)
    assert words in str(err.value)


def test_asf_structure_errors():
    with pytest.raises(AcclaimError, match=r"bad\.asf:\d+: bone 'leg' is not in ':hierarchy'"):
        parse_asf(ASF_TEXT.replace("    hipbone leg\r\n", ""), "bad.asf")
    with pytest.raises(AcclaimError, match="has no 'end'"):
        parse_asf(ASF_TEXT.replace("    dof rz ry rx\r\n  end\r\n", "    dof rz ry rx\r\n"), "bad.asf")
    with pytest.raises(AcclaimError, match="no length"):
        parse_asf(ASF_TEXT.replace("     length 40\r\n", ""), "bad.asf")
    with pytest.raises(AcclaimError, match="no ':root'"):
        parse_asf(ASF_TEXT.split(":root")[0] + ":bonedata" + ASF_TEXT.split(":bonedata")[1], "bad.asf")


def test_source_folders_and_archives_pair_amc_with_their_folder_asf(tmp_path):
    src = tmp_path / "mini"
    for actor in ("aa", "bb"):
        (src / actor).mkdir(parents=True)
        (src / actor / f"{actor}.asf").write_bytes((AMC / "test.asf").read_bytes())
        (src / actor / f"HDM_{actor}_walk_001_60.amc").write_bytes((AMC / "test.amc").read_bytes())
    (src / "bb" / "HDM_bb_bad_002_60.amc").write_text("\n".join(AMC_LINES[:-1]))
    (src / "cc").mkdir()
    (src / "cc" / "orphan.amc").write_bytes((AMC / "test.amc").read_bytes())
    results = sorted(iter_amc_source(src), key=str)
    clips = [r for r in results if not isinstance(r, AcclaimError)]
    errors = sorted(str(r) for r in results if isinstance(r, AcclaimError))
    assert sorted(c.name for c in clips) == ["mini/aa/HDM_aa_walk_001_60", "mini/bb/HDM_bb_walk_001_60"]
    assert all(c.fps == pytest.approx(60.0) for c in clips)
    assert len(errors) == 2
    assert errors[0].startswith("mini/bb/HDM_bb_bad_002_60.amc:") and "truncated frame 5" in errors[0]
    assert errors[1].startswith("mini/cc/orphan.amc:0: no ASF skeleton in mini/cc/")
    archive = tmp_path / "mini.tar.xz"
    with tarfile.open(archive, "w:xz") as tar:
        tar.add(src, arcname="mini")
    from_archive = sorted((r for r in iter_amc_source(archive) if not isinstance(r, AcclaimError)),
                          key=lambda c: c.name)
    assert [c.name for c in from_archive] == sorted(c.name for c in clips)
    np.testing.assert_array_equal(from_archive[0].motion, min(clips, key=lambda c: c.name).motion)
