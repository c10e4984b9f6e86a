import pytest
import torch

from humanscene.config import HumanNetConfig
from humanscene.constants import CONTACT_SEGMENTS
from humanscene.geometry.boxes2d import box_centre, box_size
from humanscene.geometry.rotations import rotation_error, rotation_z
from humanscene.geometry.transforms import project
from humanscene.models.human_net import (
    CAMERA_FROM_BODY,
    POSE_INPUT_DIM,
    HumanNet,
    HumanParams,
    bbox_info,
    build_human_net,
    camera_frame_body,
    crop_to_full_translation,
    floor_scaled_camera,
    headed_roots,
    heading_targets,
    human_net_inputs,
    level_frames,
    person_crop_boxes,
    person_floor_info,
    pose_in_camera,
    pose_in_world,
    pose_input,
)

K = torch.tensor([[[300.0, 0, 190], [0, 300, 110], [0, 0, 1]]])


def small_net(**settings) -> HumanNet:
    """A small untrained HumanNet for anny, without relation unless asked."""
    settings = {"backbone": "resnet18", "crop_size": 64, "relation": False, **settings}
    return HumanNet(**settings).eval()


def test_camera_from_body_is_a_rotation_taking_up_to_image_up():
    assert torch.allclose(CAMERA_FROM_BODY @ CAMERA_FROM_BODY.T, torch.eye(3))
    assert torch.det(CAMERA_FROM_BODY) > 0
    up, facing = torch.tensor([0.0, 0, 1]), torch.tensor([0.0, -1, 0])
    assert torch.equal(CAMERA_FROM_BODY @ up, torch.tensor([0.0, -1, 0]))
    assert torch.equal(CAMERA_FROM_BODY @ facing, torch.tensor([0.0, 0, -1]))


def test_crop_camera_gives_back_the_translation_and_its_projection(anny_body):
    """A body at a known translation: its crop camera (from the crop box around
    its projection) turns back into that translation, and the root's
    perspective projection lands where the weak-perspective crop camera puts it."""
    transl = torch.tensor([[0.4, 0.2, 3.5]])
    out = anny_body(torch.eye(3).expand(1, 24, 3, 3), anny_body.mean_shape()[None],
                    torch.zeros(1, 3))  # fmt: skip
    vertices = out.vertices @ CAMERA_FROM_BODY.T + transl[:, None]
    pixels = project(vertices, K)[0]
    box = torch.cat([pixels.amin(0), pixels.amax(0)])[None]
    crop = person_crop_boxes(box)
    side = box_size(crop)[:, :1]
    scale = 2 * 300.0 / (side * transl[:, 2:])  # f = 300
    shift = transl[:, :2] - 2 * (box_centre(crop) - K[:, :2, 2]) / (side * scale)
    camera = torch.cat([scale, shift], dim=1)
    assert torch.allclose(crop_to_full_translation(camera, crop, K), transl, atol=1e-5)
    root_pixel = project(transl[:, None], K)[0, 0]
    centre = (crop[0, :2] + crop[0, 2:]) / 2
    side = crop[0, 2] - crop[0, 0]
    s, tx, ty = camera[0]
    weak = centre + side / 2 * s * torch.stack([tx, ty])
    assert torch.allclose(root_pixel, weak, atol=1e-3)
    assert 0.5 < s < 1.5  # the crop holds the body at about the regressor's scale


def test_person_crop_boxes_and_bbox_info():
    crop = person_crop_boxes(torch.tensor([[100.0, 20, 140, 220]]))
    assert torch.allclose(crop, torch.tensor([[10.0, 10, 230, 230]]))
    info = bbox_info(torch.tensor([[40.0, -10, 340, 290]]), K)
    # centre (190, 140) is 0 and 30 px from the principal point; side 300 = f
    assert torch.allclose(info, torch.tensor([[0.0, 0.28, (1 - 0.24) / 0.06]]))


def test_pose_frames_round_trip(rng):
    pose = rotation_z(torch.rand(2, 24, generator=rng) * 6)
    transl = torch.randn(2, 3, generator=rng)
    world_from_camera = torch.eye(4).repeat(2, 1, 1)
    world_from_camera[:, :3, :3] = rotation_z(torch.tensor([0.3, -1.2]))
    world_from_camera[:, :3, 3] = torch.tensor([1.0, -2, 1.5])
    camera_pose, camera_root = pose_in_camera(pose, transl, world_from_camera)
    back_pose, back_root = pose_in_world(camera_pose, camera_root, world_from_camera)
    assert torch.allclose(back_pose, pose, atol=1e-5)
    assert torch.allclose(back_root, transl, atol=1e-5)


def test_camera_frame_body_matches_the_world_body(anny_body, rng):
    """The body built in HumanNet's camera frames, moved to the world, is the
    body model's own world-frame output."""
    pose = rotation_z(torch.rand(1, 24, generator=rng) * 0.5)
    transl = torch.tensor([[0.5, 2.0, 0.9]])
    world_from_camera = torch.eye(4)[None].clone()
    world_from_camera[0, :3, :3] = torch.tensor([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    world_from_camera[0, :3, 3] = torch.tensor([0.0, -1.0, 1.2])
    shape = anny_body.mean_shape()[None]
    world = anny_body(pose, shape, transl).vertices
    camera_pose, camera_root = pose_in_camera(pose, transl, world_from_camera)
    params = HumanParams(camera_pose, shape, torch.zeros(1, 3), camera_root)
    vertices, _ = camera_frame_body(anny_body, params)
    rotation, offset = world_from_camera[0, :3, :3], world_from_camera[0, :3, 3]
    assert torch.allclose(vertices @ rotation.T + offset, world, atol=1e-4)


@pytest.mark.parametrize("relation", [False, True])
def test_human_net_outputs(relation, rng):
    net = small_net(object_backbone="resnet18", object_crop_size=32, relation=relation)
    crops = torch.randn(2, 3, 64, 64, generator=rng)
    boxes = torch.tensor([[10.0, 10, 110, 110], [50.0, 20, 150, 120]])
    objects = {
        "object_crops": torch.randn(3, 3, 32, 32, generator=rng),
        "object_boxes": torch.tensor(
            [[0.0, 0, 50, 50], [60.0, 60, 90, 99], [5, 5, 9, 9]]
        ),
        "object_frames": torch.tensor([0, 0, 1]),
    }
    out = net(crops, boxes, K.expand(2, 3, 3), **(objects if relation else {}))
    assert out.pose.shape == (2, 24, 3, 3) and out.shape.shape == (2, 6)
    assert ((out.shape > 0) & (out.shape < 1)).all()  # anny phenotypes
    assert torch.allclose(
        out.pose @ out.pose.transpose(-1, -2), torch.eye(3), atol=1e-5
    )
    assert (out.transl[:, 2] > 0).all()
    if relation:
        with pytest.raises(ValueError, match="pass them"):
            net(crops, boxes, K.expand(2, 3, 3))
        moved = dict(objects, object_boxes=objects["object_boxes"] + 20)
        assert not torch.allclose(
            net(crops, boxes, K.expand(2, 3, 3), **moved).camera, out.camera
        )
        # the objects' features made apart give the same people
        features = net.eval().object_features(objects["object_crops"])
        given = dict(objects, object_crops=None, object_features=features)
        with torch.no_grad():
            expected = net(crops, boxes, K.expand(2, 3, 3), **objects)
            apart = net(crops, boxes, K.expand(2, 3, 3), **given)
        assert torch.allclose(apart.camera, expected.camera, atol=1e-5)
        assert torch.allclose(apart.pose, expected.pose, atol=1e-5)


def test_human_net_takes_its_sizes_from_the_body_model(fake_smplx_file, rng):
    from humanscene.body import load_body_model

    body = load_body_model("smplx", model_path=fake_smplx_file)
    config = HumanNetConfig(backbone="resnet18", crop_size=64, relation=False)
    net = build_human_net(config, body).eval()
    crops = torch.randn(1, 3, 64, 64, generator=rng)
    out = net(crops, torch.tensor([[10.0, 10, 110, 110]]), K)
    assert out.pose.shape == (1, 22, 3, 3) and out.shape.shape == (1, 10)
    assert net.shape_range is None  # SMPL-X betas are unbounded
    vertices, joints = camera_frame_body(body, out)
    assert vertices.shape == (1, 10475, 3) and joints.shape == (1, 24, 3)


def tilted_camera(height: float = 1.4, pitch_deg: float = 20.0) -> torch.Tensor:
    """world_from_camera (1, 4, 4): looking along world +y, tilted down."""
    pitch = torch.deg2rad(torch.tensor(pitch_deg))
    c, s = torch.cos(pitch), torch.sin(pitch)
    forward = torch.stack([torch.tensor(0.0), c, -s])
    down = torch.stack([torch.tensor(0.0), -s, -c])
    pose = torch.eye(4)
    pose[:3, :3] = torch.stack([torch.tensor([1.0, 0, 0]), down, forward], dim=1)
    pose[2, 3] = height
    return pose[None]


def test_floor_info_finds_the_feet_and_implies_their_crop_scale():
    """A person box whose bottom edge is the image of a floor point: the floor
    numbers give that point's depth, the camera height and gravity, and the
    implied crop scale turns back into that depth."""
    pose = tilted_camera()
    feet_world = torch.tensor([0.3, 3.0, 0.0])
    feet_cam = pose[0, :3, :3].T @ (feet_world - pose[0, :3, 3])
    u, v = project(feet_cam[None, None], K)[0, 0]
    box = torch.tensor([[u - 30, v - 160, u + 30, v]])
    crop = person_crop_boxes(box)
    info = person_floor_info(box, crop, K, pose)
    assert info[0, :2].tolist() == [1.0, 1.0]
    assert torch.allclose(info[0, 2].exp(), feet_cam[2], rtol=1e-5)
    assert torch.allclose(info[0, 3], torch.tensor(1.4))
    assert torch.allclose(info[0, 5:], pose[0, 2, :3])  # world up, camera frame
    camera = torch.stack([info[0, 4], torch.tensor(0.0), torch.tensor(0.0)])[None]
    depth = crop_to_full_translation(camera, crop, K)[0, 2]
    assert torch.allclose(depth, feet_cam[2], rtol=1e-5)
    # a box above the horizon never meets the floor; no pose: all unknown
    high = torch.tensor([[150.0, 0, 200, 10]])
    above = person_floor_info(high, person_crop_boxes(high), K, tilted_camera(1.4, -30))
    assert above[0, 0] == 1 and above[0, 1] == 0 and above[0, 2] == 0
    assert torch.equal(person_floor_info(box, crop, K), torch.zeros(1, 8))


def test_floor_info_switch_and_unknown_pose():
    """With ``floor_info`` the camera pose changes the output for the same crop,
    and None (an unknown pose) is the all-zero input; without it the inputs
    carry no floor numbers."""
    torch.manual_seed(0)
    net = small_net()
    images = torch.rand(1, 3, 120, 160)
    box = torch.tensor([[50.0, 10, 90, 110]])
    with torch.no_grad():
        low = net(
            **human_net_inputs(
                net, images, box, K, world_from_camera=tilted_camera(1.0)
            )
        )
        high = net(
            **human_net_inputs(
                net, images, box, K, world_from_camera=tilted_camera(2.5)
            )
        )
        unknown = net(**human_net_inputs(net, images, box, K))
        zeros = net(
            **{**human_net_inputs(net, images, box, K), "floor": torch.zeros(1, 8)}
        )
    assert not torch.allclose(low.camera, high.camera)
    assert torch.equal(unknown.camera, zeros.camera)
    plain = small_net(floor_info=False)
    assert "floor" not in human_net_inputs(
        plain, images, box, K, world_from_camera=tilted_camera()
    )


def test_the_mean_camera_puts_the_root_at_the_feet_depth():
    """With the floor known, the regressor's mean crop camera means 'the root is
    as deep as the floor point under the box'; unknown, it is the plain mean."""
    torch.manual_seed(0)
    net = small_net()
    for decoder in net.decoders:
        torch.nn.init.zeros_(decoder.weight)
    images = torch.rand(1, 3, 240, 320)
    box = torch.tensor([[140.0, 60, 180, 200]])
    pose = tilted_camera(1.4, 15)
    with torch.no_grad():
        inputs = human_net_inputs(net, images, box, K, world_from_camera=pose)
        known = net(**inputs)
        unknown = net(**human_net_inputs(net, images, box, K))
    assert torch.allclose(known.transl[0, 2], inputs["floor"][0, 2].exp(), rtol=1e-4)
    assert torch.allclose(unknown.camera, torch.tensor([[0.9, 0.0, 0.0]]))


def test_level_frame_of_an_upright_person_facing_the_camera():
    """Level camera, box on the optical axis: the level frame is identity; a
    camera pitched down: a world-upright person facing the camera along the
    ray is the level frame, and its heading bin is 0."""
    centred = person_crop_boxes(torch.tensor([[170.0, 30, 210, 190]]))
    assert torch.allclose(level_frames(centred, K, None), torch.eye(3)[None], atol=1e-6)
    pose = tilted_camera(1.4, 20)
    floor = person_floor_info(centred, centred, K, pose)
    level = level_frames(centred, K, floor)
    assert torch.allclose(level @ level.transpose(1, 2), torch.eye(3)[None], atol=1e-6)
    # facing the camera: the body's facing (-y canonical) points back along the ray
    ray = torch.tensor([0.0, 0.0, 1.0])  # the crop centre is the principal point
    up_world = pose[0, :3, :3] @ (
        CAMERA_FROM_BODY @ level[0] @ torch.tensor([0.0, 0, 1])
    )
    facing_cam = CAMERA_FROM_BODY @ level[0] @ torch.tensor([0.0, -1, 0])
    assert torch.allclose(up_world, torch.tensor([0.0, 0, 1]), atol=1e-6)
    assert facing_cam @ ray < 0 and abs(facing_cam @ pose[0, 2, :3]) < 1e-6
    assert heading_targets(level, level, 12).item() == 0


def test_heading_bins_round_trip_the_root_rotation():
    """A root turned by a known heading (and tilted a little) falls in the bin
    nearest that heading, and the bin plus the residual rotation rebuilds it."""
    box = person_crop_boxes(torch.tensor([[40.0, 30, 80, 190]])).expand(7, 4)
    floor = person_floor_info(
        box, box, K.expand(7, 3, 3), tilted_camera(1.4, 25).expand(7, 4, 4)
    )
    level = level_frames(box, K.expand(7, 3, 3), floor)
    headings = torch.deg2rad(torch.tensor([0.0, 29, 31, 95, 179, -150, -14]))
    tilt = pose_in_world(
        torch.eye(3).expand(7, 1, 3, 3), torch.zeros(7, 3), torch.eye(4).expand(7, 4, 4)
    )[0][:, 0]
    lean = torch.tensor([[1.0, 0, 0], [0, 0.995, -0.0998], [0, 0.0998, 0.995]])
    root = level @ rotation_z(headings) @ lean @ tilt
    bins = heading_targets(root, level, 12)
    assert bins.tolist() == [0, 1, 1, 3, 6, 7, 0]
    residual = rotation_z(-bins.float() * torch.pi / 6) @ level.transpose(1, 2) @ root
    assert torch.allclose(headed_roots(level, bins, 12, residual), root, atol=1e-5)


def test_heading_head_builds_the_root_from_the_given_or_the_likeliest_bin():
    torch.manual_seed(0)
    net = small_net()
    images = torch.rand(2, 3, 120, 160)
    boxes = torch.tensor([[50.0, 10, 90, 110], [20.0, 20, 60, 100]])
    inputs = human_net_inputs(net, images, boxes, K.expand(2, 3, 3))
    with torch.no_grad():
        free = net(**inputs)
        likeliest = free.heading_logits.argmax(1)
        same = net(**inputs, heading=likeliest)
        turned = net(**inputs, heading=(likeliest + 6) % 12)
    assert free.heading_logits.shape == (2, 12)
    assert torch.allclose(free.pose, same.pose)
    # six bins on: the same root turned half a turn about the level vertical
    level = level_frames(inputs["crop_boxes"], inputs["K"], inputs["floor"])
    half_turn = level @ rotation_z(torch.tensor(torch.pi)) @ level.transpose(1, 2)
    assert torch.allclose(half_turn @ free.pose[:, 0], turned.pose[:, 0], atol=1e-5)
    assert torch.equal(free.pose[:, 1:], turned.pose[:, 1:])
    with torch.no_grad(), torch.autocast("cpu", torch.bfloat16):
        mixed = net(**inputs)
    assert rotation_error(mixed.pose[:, 0]).max() < 1e-5  # composed in float32
    plain = small_net(heading_bins=0)
    assert plain(**inputs).heading_logits is None


def test_positive_scale_keeps_the_crop_scale_positive_and_the_mean():
    camera = torch.tensor([[0.9, 0.1, 0.2], [-3.0, 0.0, 0.0], [0.95, 0, 0]])
    floor = torch.zeros(3, 8)
    mapped = floor_scaled_camera(camera, floor, positive=True)
    assert mapped[0, 0] == pytest.approx(0.9) and mapped[1, 0] > 0
    assert mapped[2, 0] == pytest.approx(0.95, abs=2e-3)  # slope 1 at the mean
    assert torch.equal(mapped[:, 1:], camera[:, 1:])
    assert torch.equal(floor_scaled_camera(camera, floor), camera)


def test_build_human_net_passes_every_setting(anny_body):
    config = HumanNetConfig(
        backbone="resnet18", crop_size=96, crop_scale=1.3, object_backbone="resnet18",
        object_crop_size=48, floor_info=False, heading_bins=8, iterations=2,
        hidden=32, dropout=0.1,
    )  # fmt: skip
    net = build_human_net(config, anny_body)
    assert net.config is config and (net.crop_size, net.crop_scale) == (96, 1.3)
    assert net.object_crop_size == 48 and net.floor_encoder is None
    assert net.heading.out_features == 8 and net.iterations == 2
    assert net.regressor[0].out_features == 32 and net.regressor[2].p == 0.1
    assert net.shape_range == (0.0, 1.0) and net.pose_joints == 24


def test_pose_input_puts_keypoints_in_crop_coordinates():
    crop = torch.tensor([[100.0, 50, 300, 250]])  # centre (200, 150), half side 100
    keypoints = torch.zeros(1, 33, 3)
    keypoints[0, 0] = torch.tensor([200.0, 150, 0.9])
    keypoints[0, 1] = torch.tensor([300.0, 50, 0.5])
    keypoints[0, 2] = torch.tensor([2000.0, 150, 0.1])  # far outside: clamped
    world = torch.full((1, 33, 3), 0.25)
    numbers = pose_input(keypoints, world, crop)
    assert numbers.shape == (1, POSE_INPUT_DIM) and numbers[0, -1] == 1
    points = numbers[0, :99].view(33, 3)
    assert torch.allclose(points[0], torch.tensor([0.0, 0, 0.9]))
    assert torch.allclose(points[1], torch.tensor([1.0, -1, 0.5]))
    assert points[2, 0] == 3.0
    assert torch.equal(numbers[0, 99:-1], world.flatten())
    nobody = pose_input(torch.zeros(1, 33, 3), world, crop)
    assert torch.equal(nobody, torch.zeros_like(nobody))  # nothing found: all zero


def test_a_photo_net_reads_blazepose_and_copes_without():
    torch.manual_seed(0)
    net = small_net(backbone="efficientnet_lite0", pose_input=True, mask_input=True)
    assert net.reads_blazepose and not small_net().reads_blazepose
    images = torch.rand(2, 3, 120, 160)
    boxes = torch.tensor([[50.0, 10, 90, 110], [20.0, 20, 60, 100]])
    keypoints = torch.rand(2, 33, 3) * torch.tensor([160.0, 120, 1])
    masks = torch.zeros(2, 120, 160, dtype=torch.bool)
    masks[:, 20:100, 30:80] = True
    inputs = human_net_inputs(
        net, images, boxes, K.expand(2, 3, 3), keypoints=keypoints,
        world=torch.rand(2, 33, 3), masks=masks,
    )  # fmt: skip
    assert inputs["crops"].shape == (2, 4, 64, 64) and inputs["pose"].shape == (2, 199)
    assert inputs["crops"][:, 3].max() == 1 and inputs["crops"][:, 3].min() == 0
    with torch.no_grad():
        seen = net(**inputs)
        unseen = net(**human_net_inputs(net, images, boxes, K.expand(2, 3, 3)))
    assert seen.pose.shape == unseen.pose.shape == (2, 24, 3, 3)
    assert not torch.allclose(seen.pose, unseen.pose)  # the keypoints count


def test_the_contact_head_scores_each_segment(rng):
    net = small_net(contact_head=True)
    crops = torch.randn(2, 3, 64, 64, generator=rng)
    boxes = torch.tensor([[10.0, 10, 110, 110], [50.0, 20, 150, 120]])
    out = net(crops, boxes, K.expand(2, 3, 3))
    assert out.contact_logits.shape == (2, len(CONTACT_SEGMENTS))
    assert small_net()(crops, boxes, K.expand(2, 3, 3)).contact_logits is None
