import torch

from humanscene.body.derivatives import shape_derivatives


def test_shape_derivatives_predict_a_small_change_of_shape(anny_body):
    pose = torch.eye(3).repeat(2, 24, 1, 1)
    shape = torch.tensor(
        [[0.5, 0.5, 0.5, 0.5, 0.5, 0.5], [0.2, 0.8, 0.4, 0.6, 0.3, 0.5]]
    )
    transl = torch.tensor([[0.0, 0, 1], [1.0, 2, 1]])
    vertices, joints = shape_derivatives(anny_body, pose, shape, transl)
    assert vertices.shape == (2, anny_body.num_vertices, 3, 6)
    assert joints.shape == (2, 24, 3, 6)
    change = torch.tensor([0.03, -0.02, 0.0, 0.02, 0.03, -0.01])
    with torch.no_grad():
        before = anny_body(pose, shape, transl)
        after = anny_body(pose, shape + change, transl)
    predicted = before.vertices + vertices @ change
    moved = (after.vertices - before.vertices).norm(dim=-1)
    error = (predicted - after.vertices).norm(dim=-1)
    assert float(moved.max()) > 0.005  # the change is visible ...
    assert float(error.max()) < 0.1 * float(moved.max())  # ... and predicted
    assert torch.allclose(before.joints + joints @ change, after.joints, atol=1e-3)
