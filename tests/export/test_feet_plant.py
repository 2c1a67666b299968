"""The Python planted feet (flag_avatar.feet.plant), the reference of web/src/feet/planter.ts: its golden
vectors are current, and what planting promises holds on them (tests/unit/feet-golden.test.ts runs the
library over the same vectors)."""

import numpy as np
import pytest
import torch
from flag_avatar import rotations as R
from flag_avatar.body.kinematics import kinematic_chain
from flag_avatar.body.stick import StickBody
from flag_avatar.feet.plant import (
    F64,
    FEET_DEFAULTS,
    LEGS,
    SOLE_ANKLE,
    SOLE_FOOT,
    FootPlanter,
    KinematicContacts,
    PlantInputError,
    PlantSkeleton,
    plant_clips,
)
from flag_avatar.feet.plant_fixtures import (
    FIXTURE,
    feet_vectors,
    fixture_skeleton,
    run_stream,
    stream_inputs,
)


@pytest.fixture(scope="module")
def stored():
    import json

    from flag_avatar.fixtures import FIXTURES

    return json.loads((FIXTURES / FIXTURE).read_text())


def _streams(fx: dict) -> dict[str, dict]:
    return {s["name"]: s for s in fx["streams"]}


def _lowest_sole(joints: list[float]) -> float:
    j = np.asarray(joints).reshape(22, 3)
    return min(min(j[a, 1] - SOLE_ANKLE, j[f, 1] - SOLE_FOOT) for _, _, a, f in LEGS)


def test_golden_vectors_are_current(stored):
    fresh = feet_vectors()
    assert [s["name"] for s in stored["streams"]] == [s["name"] for s in fresh["streams"]]
    for old, new in zip(stored["streams"], fresh["streams"], strict=True):
        for a, b in zip(old["frames"], new["frames"], strict=True):
            ea, eb = a["expected"], b["expected"]
            for key in ("planted", "released", "restart"):
                assert ea[key] == eb[key], (old["name"], key)
            for key in ("joints", "translation", "leg_pose", "weight", "contact"):
                np.testing.assert_allclose(eb[key], ea[key], atol=1e-7, err_msg=f"{old['name']} {key}")


def test_the_streams_cover_every_branch(stored):
    frames = [f["expected"] for s in stored["streams"] for f in s["frames"]]
    released = {r for e in frames for r in e["released"]}
    assert released >= {"contact", "stretch", "slip", "gap", "teleport", "reset"}
    assert {e["restart"] for e in frames} >= {None, "gap", "teleport", "reset"}
    assert max(e["pelvis_drop"] for e in frames) > 0.1
    assert any(0 < w < 1 for e in frames for w in e["weight"])  # a release blend


def test_planted_feet_hold_their_place_and_every_sole_stays_above_the_floor(stored):
    """A held foot stays exactly where it touched down while its leg has room; where the hip has moved
    beyond soft_reach of the leg's length (or the crouch has not caught up yet), the eased reach draws the
    ankle in towards the hip, horizontally by no more than the eased share of the leg's length."""
    skeleton = fixture_skeleton(stored)
    eased = 0
    for s in stored["streams"]:
        floor, soft = s["options"]["floor_height"], s["options"]["soft_reach"]
        rest = skeleton.rest(torch.tensor([s["betas"]], dtype=torch.float64))[0].numpy()
        held: dict[int, np.ndarray] = {}  # where each held foot is shown while its leg has room
        holding: set[int] = set()
        for f in s["frames"]:
            e = f["expected"]
            assert _lowest_sole(e["joints"]) > floor - 1e-6, s["name"]
            j = np.asarray(e["joints"]).reshape(22, 3)
            for side, (hip, knee, ankle, foot) in enumerate(LEGS):
                if not (e["planted"][side] and e["weight"][side] == 1.0) or e["released"][side] or e["restart"]:
                    held.pop(side, None)
                    holding.discard(side)
                    if not (e["planted"][side] and e["weight"][side] == 1.0):
                        continue
                first = side not in holding
                holding.add(side)
                length = np.linalg.norm(rest[hip] - rest[knee]) + np.linalg.norm(rest[knee] - rest[ankle])
                if np.linalg.norm(j[ankle] - j[hip]) < soft * length - 1e-6 and not first:
                    # Held where it touched down, turned as it touched down: ankle and toe stay put.
                    ref = held.setdefault(side, j[[ankle, foot]].copy())
                    assert np.abs(j[[ankle, foot]] - ref).max() < 1e-6, s["name"]
                elif side in held:
                    eased += 1
                    shift = np.hypot(*(j[ankle] - held[side][0])[[0, 2]])
                    assert shift <= (1 - soft) * length + 1e-3, s["name"]
    assert eased > 0  # the streams reach the eased range


def test_the_crouch_lowers_the_body_as_the_model_rises(stored):
    crouch = _streams(stored)["crouch"]
    rise = np.array([f["translation"][1] for f in crouch["frames"]])
    drop = np.array([f["expected"]["pelvis_drop"] for f in crouch["frames"]])
    assert all(f["expected"]["planted"] == [True, True] for f in crouch["frames"])
    assert drop.max() > 0.1 and drop.max() <= FEET_DEFAULTS.max_pelvis_drop
    # It follows the rise about drop_time later (a critically damped follow lags by about its time
    # constant), and with no sharper turn than the rise's.
    lag = round(crouch["options"]["drop_time"] * 30)
    assert np.corrcoef(rise[: len(rise) - lag], drop[lag:])[0, 1] > 0.99
    assert np.abs(np.diff(drop, 2)).max() <= np.abs(np.diff(rise, 2)).max()


def test_the_walk_alternates_planted_and_swinging_feet(stored):
    for name in ("walk", "walk_estimated"):
        planted = np.array([f["expected"]["planted"] for f in _streams(stored)[name]["frames"]])
        assert planted[:, 0].any() and planted[:, 1].any(), name
        assert (planted[:, 0] != planted[:, 1]).any(), name


def test_a_batch_of_streams_plants_as_each_stream_alone(stored):
    """plant_clips (every stream stepped together, as the evaluation runs) against FootPlanter per stream."""
    skeleton = fixture_skeleton(stored)
    chosen = [s for s in stored["streams"] if not any(f["reset_before"] for f in s["frames"])
              and s["options"]["release_time"] == FEET_DEFAULTS.release_time]
    rows, ids, contacts, floor = [], [], [], []
    for k, s in enumerate(chosen):
        for f in s["frames"]:
            rows.append((s, f))
            ids.append(k)
            floor.append(s["options"]["floor_height"])
            contacts.append(f["contacts"] if f["contacts"] is not None else [np.nan, np.nan])
    x = [stream_inputs(f) for _, f in rows]

    def cat(key: str) -> torch.Tensor:
        return torch.cat([v[key] for v in x])

    betas = torch.stack([torch.tensor(np.float32(s["betas"]), dtype=F64) for s, _ in rows])
    given = torch.tensor(contacts, dtype=F64)
    # The batch reads given contacts for every row; where a stream estimated them, take the estimate.
    alone = {s["name"]: run_stream(skeleton, s) for s in chosen}
    est = torch.cat([torch.cat([r.report.contact for r in alone[s["name"]]]) for s in chosen])
    given = torch.where(torch.isnan(given), est, given)
    out = plant_clips(skeleton, np.array(ids), betas, cat("pose"), cat("world_pose"), cat("translation"),
                      cat("time"), cat("head"), torch.tensor(floor, dtype=F64), given)
    want = torch.cat([torch.cat([r.joints for r in alone[s["name"]]]) for s in chosen])
    torch.testing.assert_close(out.joints, want, atol=1e-12, rtol=0)
    planted = torch.cat([torch.cat([r.report.planted for r in alone[s["name"]]]) for s in chosen])
    assert torch.equal(out.planted, planted)


def test_kinematic_contacts_estimate_low_and_slow_feet():
    src = KinematicContacts(1)
    joints = StickBody(dtype=F64).template[None].clone()  # feet at 0.08 / 0.02: soles on the floor
    floor = torch.zeros(1, dtype=F64)
    first = src.estimate(joints, torch.tensor([0.0], dtype=F64), floor, torch.tensor([False]))
    assert first.tolist() == [[1.0, 1.0]]
    moved = joints.clone()
    moved[:, [7, 10], 0] += 0.1  # the left foot slides 3 m/s
    second = src.estimate(moved, torch.tensor([1 / 30], dtype=F64), floor, torch.tensor([False]))
    assert second.tolist() == [[0.0, 1.0]]
    lifted = joints.clone()
    lifted[:, [8, 11], 1] += 0.5
    third = src.estimate(lifted, torch.tensor([2 / 30], dtype=F64), floor, torch.tensor([True]))
    assert third.tolist() == [[1.0, 0.0]]


def test_bad_input_names_the_field():
    skeleton = PlantSkeleton.of(StickBody(dtype=F64))
    planter = FootPlanter(skeleton, 2)
    pose = torch.zeros(2, 66, dtype=F64)
    j, _ = kinematic_chain(skeleton.rest(torch.zeros(2, 10)), R.axis_angle_to_matrix(pose.reshape(2, 22, 3)))
    ok = {"betas": torch.zeros(2, 10), "pose": pose, "world_pose": pose, "translation": torch.zeros(2, 3),
          "joints": j, "time": torch.zeros(2), "head": torch.zeros(2, 3)}
    planter.plant(**ok)
    for name, bad in (("betas", torch.zeros(2, 9)), ("translation", torch.full((2, 3), float("nan"))),
                      ("time", torch.zeros(3)), ("contacts", torch.zeros(2, 3))):
        with pytest.raises(PlantInputError) as err:
            planter.plant(**{**ok, name: bad})
        assert err.value.field == name


def test_the_skeleton_of_a_body_matches_its_rest_joints():
    body = StickBody.default()
    skeleton = PlantSkeleton.of(body)
    betas = torch.randn(3, 10, generator=torch.Generator().manual_seed(0), dtype=F64)
    torch.testing.assert_close(skeleton.rest(betas), body.rest_joints(betas.float()).double(), atol=1e-6, rtol=0)


def test_a_touching_down_foot_is_held_ahead_along_its_motion():
    """The anchor is led touchdown_lead seconds along the model ankle's (smoothed) horizontal velocity."""
    from dataclasses import replace

    body = StickBody(dtype=F64)
    skeleton = PlantSkeleton.of(body)
    n, fps, speed = 12, 30.0, 0.2
    t = torch.arange(n, dtype=F64) / fps
    translation = torch.zeros(n, 3, dtype=F64)
    translation[:, 2] = speed * t
    pose = torch.zeros(n, 66, dtype=F64)
    contacts = torch.zeros(n, 2, dtype=F64)
    contacts[6:] = 1.0  # both feet called down at frame 6, the body still gliding on
    ankles = [a for _, _, a, _ in LEGS]
    free_z = (skeleton.rest(torch.zeros(1, 10, dtype=F64))[0, ankles, 2] + translation[6, 2]).numpy()
    for lead in (0.0, 0.12):
        o = replace(FEET_DEFAULTS, touchdown_lead=lead, max_slip=1.0)
        out = plant_clips(skeleton, np.zeros(n, int), torch.zeros(n, 10, dtype=F64), pose, pose, translation, t,
                          translation + 1.6, torch.zeros(n, dtype=F64), contacts, o)
        held_z = out.joints[6:, ankles, 2].numpy()
        # Held: in place within the eased reach's millimetre, lead * speed ahead of the model's ankle at
        # touchdown (the smoothed velocity is within 1% of the glide's after 5 frames of 0.03 s).
        np.testing.assert_allclose(held_z, np.broadcast_to(held_z[0], held_z.shape), atol=1e-3)
        np.testing.assert_allclose(held_z[0], free_z + lead * speed, atol=5e-4)


def test_the_touchdown_lead_stays_within_the_legs_reach():
    from flag_avatar.feet.blend import lead_share

    hip = [0.0, 0.9, 0.0]
    assert lead_share([0.0, 0.1, 0.0], [0.0, 0.05], hip, 0.85) == 1.0  # well within: all of it
    assert lead_share([0.5, 0.1, 0.0], [0.05, 0.0], hip, 0.85) == 0.0  # already beyond: none
    assert lead_share([0.0, 0.1, 0.0], [0.0, 0.0], hip, 0.85) == 1.0  # no motion
    k = lead_share([0.0, 0.1, 0.2], [0.0, 0.4], hip, 0.85)
    assert 0 < k < 1
    assert np.hypot(0.8, 0.2 + k * 0.4) == pytest.approx(0.85, abs=1e-12)  # it ends at the reach
