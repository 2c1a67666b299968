from dataclasses import replace

import pytest
import torch
from flag_avatar.hands.fixtures import (
    CONFIG,
    REGION,
    SyntheticDecoder,
    latent_fit_vectors,
    post_process_vectors,
)
from flag_avatar.hands.latent_fit import (
    LatentFitConfig,
    fit_latent,
    observation_residual,
)


def _inputs(g: dict):
    n = len(g["z0"])
    rest = torch.tensor(g["rest"], dtype=torch.float64).reshape(1, 22, 3).expand(n, 22, 3)
    obs = torch.tensor(g["observation"], dtype=torch.float64).reshape(n, 3, 9)
    vis = torch.tensor(g["hand_visible"], dtype=torch.float64)
    z0 = torch.tensor(g["z0"], dtype=torch.float64)
    return rest, obs, vis, z0


def test_golden_vectors_are_current(fixture_json):
    stored = fixture_json("latent-fit.json")
    fresh = latent_fit_vectors()
    assert stored["steps"] == fresh["steps"]
    for key in ("z0", "z", "pose", "energy_start", "energy_end", "residual_at_z0", "observation"):
        torch.testing.assert_close(torch.tensor(stored[key]), torch.tensor(fresh[key]), atol=1e-9, rtol=1e-9)
    for key in ("mu", "log_sigma", "z", "energy_end"):
        torch.testing.assert_close(torch.tensor(stored["region"][key]), torch.tensor(fresh["region"][key]),
                                   atol=1e-9, rtol=1e-9)


def test_post_process_golden_vectors_are_current(fixture_json):
    stored, fresh = fixture_json("hands-post.json"), post_process_vectors()
    assert stored["ik"]["clamped"] == fresh["ik"]["clamped"]
    for part, key in (("ik", "out_pose"), ("ik", "goal_position"), ("one_euro", "out"), ("one_euro", "x")):
        want, got = torch.tensor(stored[part][key]), torch.tensor(fresh[part][key])
        torch.testing.assert_close(got, want, atol=1e-9, rtol=1e-9)
    # The set covers both solved and out-of-reach arms.
    flags = [c for row in fresh["ik"]["clamped"] for c in row]
    assert any(flags) and not all(flags)


def test_a_carried_jacobian_lowers_the_energy_with_one_row_per_round():
    g = latent_fit_vectors()
    rest, obs, vis, z0 = _inputs(g)
    dec = SyntheticDecoder()
    rows: list[int] = []

    def counting(z):
        rows.append(z.shape[1])
        return dec(z)

    first = fit_latent(dec, rest, obs, vis, z0, CONFIG)
    nxt = torch.tensor(g["next_frame"]["observation"], dtype=torch.float64).reshape(obs.shape)
    res = fit_latent(counting, rest, nxt, vis, first.z, CONFIG,
                     first.damping, first.jacobian, first.jacobian_age)
    tracked = (vis > 0.5).any(-1)
    assert rows[0] == 1  # every tracked frame starts from its carried Jacobian
    assert bool((res.energy_end[tracked] <= res.energy_start[tracked]).all())
    assert res.jacobian_age.tolist() == g["next_frame"]["jacobian_age"]


def test_fit_lowers_the_energy_and_brings_the_hands_in(fixture_json):
    g = fixture_json("latent-fit.json")
    rest, obs, vis, z0 = _inputs(g)
    dec = SyntheticDecoder()
    res = fit_latent(dec, rest, obs, vis, z0, CONFIG)
    tracked = (vis > 0.5).any(-1)
    assert bool((res.energy_end[tracked] < 0.5 * res.energy_start[tracked]).all())
    # A frame with no tracked hand keeps its start.
    assert int(res.steps[~tracked].sum()) == 0
    torch.testing.assert_close(res.z[~tracked], z0[~tracked])
    # Hand position residuals (rows 6:9 left, 15:18 right) shrink where tracked.
    before = observation_residual(rest, dec(z0[:, None])[:, 0].double(), obs, vis, CONFIG)
    after = observation_residual(rest, res.pose, obs, vis, CONFIG)
    for rows, hand in ((slice(6, 9), 0), (slice(15, 18), 1)):
        sel = vis[:, hand] > 0.5
        assert bool((after[sel, rows].norm(dim=-1) < before[sel, rows].norm(dim=-1)).all())


def test_hidden_hands_do_not_enter_the_residual(fixture_json):
    g = fixture_json("latent-fit.json")
    rest, obs, vis, z0 = _inputs(g)
    pose = SyntheticDecoder()(z0[:, None])[:, 0].double()
    r = observation_residual(rest, pose, obs, vis, LatentFitConfig())
    assert r.shape == (len(z0), 24)
    assert bool((r[vis[:, 0] < 0.5, 6:15] == 0).all())
    assert bool((r[vis[:, 1] < 0.5, 15:24] == 0).all())


def test_zero_iterations_change_nothing(fixture_json):
    rest, obs, vis, z0 = _inputs(fixture_json("latent-fit.json"))
    res = fit_latent(SyntheticDecoder(), rest, obs, vis, z0, replace(CONFIG, iterations=0))
    torch.testing.assert_close(res.z, z0.float().double())
    torch.testing.assert_close(res.energy_end, res.energy_start)


def test_region_prior_of_n0i_is_the_origin_prior(fixture_json):
    rest, obs, vis, z0 = _inputs(fixture_json("latent-fit.json"))
    dec = SyntheticDecoder()
    origin = fit_latent(dec, rest, obs, vis, z0, CONFIG)
    region = fit_latent(dec, rest, obs, vis, z0, REGION, prior_mean=torch.zeros_like(z0),
                        prior_std=torch.ones_like(z0))
    torch.testing.assert_close(region.z, origin.z, atol=1e-12, rtol=0)
    torch.testing.assert_close(region.energy_end, origin.energy_end, atol=1e-9, rtol=1e-12)


def test_region_prior_holds_the_confident_dimensions(fixture_json):
    """Dimensions the region is sure of (small sigma) stay near its mean; the others are free to reach."""
    rest, obs, vis, z0 = _inputs(fixture_json("latent-fit.json"))
    dec = SyntheticDecoder()
    std = torch.ones_like(z0)
    std[:, :33] = 0.05
    res = fit_latent(dec, rest, obs, vis, z0, replace(REGION, iterations=8), prior_mean=z0, prior_std=std)
    tracked = (vis > 0.5).any(-1)
    moved = (res.z - z0)[tracked].abs()
    assert float(moved[:, :33].mean()) < 0.2 * float(moved[:, 33:].mean())
    assert bool((res.energy_end[tracked] < res.energy_start[tracked]).all())


def test_the_prior_and_its_arguments_must_agree(fixture_json):
    with pytest.raises(ValueError, match="LatentFitConfig.prior"):
        LatentFitConfig(prior="normal")  # type: ignore[arg-type]
    rest, obs, vis, z0 = _inputs(fixture_json("latent-fit.json"))
    with pytest.raises(ValueError, match="needs prior_mean"):
        fit_latent(SyntheticDecoder(), rest, obs, vis, z0, REGION)
    with pytest.raises(ValueError, match="takes no prior_mean"):
        fit_latent(SyntheticDecoder(), rest, obs, vis, z0, CONFIG, prior_mean=z0,
                   prior_std=torch.ones_like(z0))
