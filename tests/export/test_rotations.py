import torch
from flag_avatar import rotations as R
from flag_avatar.fixtures import rotation_vectors


def test_golden_vectors_are_current(fixture_json):
    stored = fixture_json("rotations.json")
    fresh = rotation_vectors()
    for key, values in fresh.items():
        torch.testing.assert_close(torch.tensor(stored[key]), torch.tensor(values), atol=1e-12, rtol=0)


def test_round_trips(fixture_json):
    g = fixture_json("rotations.json")
    aa = torch.tensor(g["axis_angle"], dtype=torch.float64)
    m = torch.tensor(g["matrix_row_major"], dtype=torch.float64).reshape(-1, 3, 3)
    torch.testing.assert_close(R.axis_angle_to_matrix(aa), m, atol=1e-12, rtol=0)
    torch.testing.assert_close(R.matrix_to_axis_angle(m), aa, atol=1e-9, rtol=0)
    torch.testing.assert_close(R.quaternion_to_matrix(R.matrix_to_quaternion(m)), m, atol=1e-12, rtol=0)
    torch.testing.assert_close(R.rot6d_to_matrix(R.matrix_to_rot6d(m)), m, atol=1e-12, rtol=0)


def test_matrices_are_rotations(fixture_json):
    m = torch.tensor(fixture_json("rotations.json")["matrix_row_major"], dtype=torch.float64).reshape(
        -1, 3, 3
    )
    eye = torch.eye(3, dtype=torch.float64).expand_as(m)
    torch.testing.assert_close(m @ m.transpose(-1, -2), eye, atol=1e-12, rtol=0)
    torch.testing.assert_close(torch.linalg.det(m), torch.ones(m.shape[0], dtype=torch.float64))


def test_axis_angle_gradient_is_finite_at_zero():
    aa = torch.zeros(4, 3, dtype=torch.float64, requires_grad=True)
    R.axis_angle_to_matrix(aa).sum().backward()
    assert torch.isfinite(aa.grad).all()
