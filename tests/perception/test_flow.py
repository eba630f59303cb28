"""The weight-free ``flow`` tracker on a recorded sim demo (build_bridge, 160x120): masks from
first-frame prompts kept through the whole episode, including while a box is in the gripper.
At this test resolution a box is about 6x6 px; the 0.8 target is measured at the simulator's
640x480 by ``benchmarks/segment_iou.py``."""

import numpy as np
import pytest

from r2rdreamer.core.errors import InputError
from r2rdreamer.perception import make_segmenter
from r2rdreamer.perception.base import ObjectPrompt
from r2rdreamer.perception.quality import IoUReport
from r2rdreamer.perception.video import VideoInput


def _track(episode, robot, prompts):
    video = VideoInput.from_episode(episode, robot=robot)
    seg = make_segmenter("flow")
    session = seg.start(video)
    for p in prompts:
        seg.add_prompt(session, p)
    report = IoUReport(dict(episode.object_names))
    frames = list(seg.propagate(session))
    for f in frames:
        report.add(f.labels, episode.cameras["front"].mask(f.t))
    return frames, report


def test_flow_keeps_every_object_through_the_episode(sim_demo):
    episode, robot = sim_demo
    m0 = episode.cameras["front"].mask(0)
    frames, report = _track(episode, robot, [ObjectPrompt(i, n, 0, mask=m0 == i)
                                             for i, n in episode.object_names.items()])
    assert [f.t for f in frames] == list(range(episode.num_frames))
    assert frames[0].labels.dtype == np.uint16 and set(frames[0].confidence) == set(episode.object_names)
    assert report.mean() >= 0.75, report.lines()
    assert min(report.mean(i) for i in episode.object_names) >= 0.55, report.lines()
    moved = [i for i in episode.object_names if (m0 == i).any() and report.per_frame[i][-1] > 0.5]
    assert moved  # objects are still found at the end


def test_a_later_prompt_is_tracked_backward_to_frame_zero(sim_demo):
    episode, robot = sim_demo
    k = 20
    mk = episode.cameras["front"].mask(k)
    frames, report = _track(episode, robot, [ObjectPrompt(i, n, k, mask=mk == i)
                                             for i, n in episode.object_names.items()])
    assert [f.t for f in frames] == list(range(episode.num_frames))
    assert all(report.per_frame[i][k] == 1.0 for i in episode.object_names)
    early = np.mean([np.mean(report.per_frame[i][:k]) for i in episode.object_names])
    assert early >= 0.75


def test_box_prompts_and_bad_prompts(sim_demo):
    episode, robot = sim_demo
    m0 = episode.cameras["front"].mask(0)
    seg = make_segmenter("flow")
    session = seg.start(VideoInput.from_episode(episode, robot=robot))
    ys, xs = np.nonzero(m0 == 1)
    seg.add_prompt(session, ObjectPrompt(1, "a", 0, box=(xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)))
    first = next(iter(seg.propagate(session)))
    inter = ((first.labels == 1) & (m0 == 1)).sum() / ((first.labels == 1) | (m0 == 1)).sum()
    assert inter > 0.8
    with pytest.raises(InputError, match="outside the 160x120 image"):
        seg.add_prompt(session, ObjectPrompt(2, "b", 0, points=np.array([[200.0, 5.0]]), labels=np.array([1])))
    with pytest.raises(InputError, match="frame 999 outside"):
        seg.add_prompt(session, ObjectPrompt(2, "b", 999, box=(0, 0, 5, 5)))
    with pytest.raises(InputError, match="already 'a'"):
        seg.add_prompt(session, ObjectPrompt(1, "other", 3, box=(0, 0, 5, 5)))
    with pytest.raises(InputError, match="give points, a box or a mask"):
        seg.add_prompt(session, ObjectPrompt(3, "c", 0))
    with pytest.raises(InputError, match="no prompts"):
        list(seg.propagate(seg.start(session.video)))


def test_an_object_prompted_later_joins_while_the_others_keep_being_tracked(sim_demo):
    episode, robot = sim_demo
    cam = episode.cameras["front"]
    ids = list(episode.object_names)
    first, late = ids[:-1], ids[-1]
    prompts = [ObjectPrompt(i, episode.object_names[i], 0, mask=cam.mask(0) == i) for i in first]
    prompts.append(ObjectPrompt(late, episode.object_names[late], 10, mask=cam.mask(10) == late))
    frames, report = _track(episode, robot, prompts)
    assert not (frames[9].labels == late).any() and report.per_frame[late][10] == 1.0
    for i in first:  # stepped through the prompt frame like any other
        assert np.mean(report.per_frame[i][8:13]) > 0.7


def test_a_box_grabcut_cannot_run_in_is_refused_not_taken_as_the_mask():
    """A box over the whole frame leaves GrabCut no background to model; the box itself is not
    taken as the mask."""
    from r2rdreamer.perception.initial import prompt_mask

    rgb = np.random.default_rng(0).integers(100, 140, (60, 80, 3), dtype=np.uint8)  # a grey table
    rgb[15:35, 15:35] = (200, 40, 40)  # the object
    with pytest.raises(InputError, match="objects\\[0\\]: GrabCut cannot separate the object"):
        prompt_mask(ObjectPrompt(1, "a", 0, box=(0, 0, 80, 60)), rgb, None, "objects[0]")
    mask = prompt_mask(ObjectPrompt(1, "a", 0, box=(10, 10, 40, 40)), rgb, None)  # a box inside runs
    assert mask[15:35, 15:35].mean() > 0.9 and mask.sum() < 1.5 * 400



def test_a_box_prompt_with_depth_keeps_what_stands_above_the_table(sim_demo):
    """A white box on a light table: GrabCut alone keeps its lit top and drops the shaded sides;
    the support surface fitted around the box puts them back (and the table pixels in the box out)."""
    from r2rdreamer.perception.initial import prompt_mask, support_height

    episode, _ = sim_demo
    cam = episode.cameras["front"]
    rgb, depth, truth = np.asarray(cam.rgb[0]), np.asarray(cam.depth[0]), cam.mask(0)
    gains = []
    for i in episode.object_names:
        ys, xs = np.nonzero(truth == i)
        box = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
        height = support_height(depth, cam.K, box)
        table = (truth == 0) & (depth > 0)
        table[:, :box[0] - 10] = table[:, box[2] + 10:] = False
        assert np.nanmedian(np.abs(height[table])) < 0.003  # the table is the surface it found
        ious = []
        for K in (cam.K, None):  # with the support surface, and colour alone
            mask = prompt_mask(ObjectPrompt(i, "o", 0, box=box), rgb, depth, K=K)
            ious.append((mask & (truth == i)).sum() / (mask | (truth == i)).sum())
        assert ious[0] > 0.85 and ious[0] >= ious[1] - 0.02, (i, ious)
        gains.append(ious[0] - ious[1])
    assert max(gains) > 0.1, gains  # what depth fixes: a box whose shaded side GrabCut dropped
    assert support_height(np.zeros_like(depth), cam.K, box) is None  # no depth around: colour alone


def test_a_held_object_is_not_taken_for_the_closed_fingers(sim_demo):
    """A closed gripper command closes the model's fingers fully, over the held box (the real
    fingers stop at its sides): the tracker checks a held object against the arm without its
    fingers, so the box stays tracked in the gripper (mean IoU 0.46 while held when the fingers'
    model hid it; 0.75 measured without)."""
    episode, robot = sim_demo
    video = VideoInput.from_episode(episode, robot=robot)
    held = np.asarray(episode.robot.gripper) >= 0.5
    t = int(np.nonzero(held)[0][5])
    m = episode.cameras["front"].mask(t)
    with_fingers, body = video.robot_pixels(t), video.robot_pixels(t, fingers=False)
    box = max(episode.object_names, key=lambda i: (with_fingers & (m == i)).sum())  # the one in the gripper
    assert (with_fingers & (m == box)).sum() > 0.5 * (m == box).sum()  # the case is real at this frame
    assert (body & (m == box)).sum() < 0.5 * (with_fingers & (m == box)).sum()
    assert not (body & ~with_fingers).any()
    m0 = episode.cameras["front"].mask(0)
    _, report = _track(episode, robot, [ObjectPrompt(i, n, 0, mask=m0 == i) for i, n in episode.object_names.items()])
    assert np.mean(np.asarray(report.per_frame[box])[held]) >= 0.65, report.lines()
