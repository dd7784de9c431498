"""Trajectory roles and the per-frame split: defaults, draws, caps, unregistered frames and bad input."""

from __future__ import annotations

import pytest

from pivot_testbed.export import ExportCondition, FrameSplit, Holdout, Roles, plan_split, resolve_roles
from pivot_testbed.export.split import evenly_spaced
from pivot_testbed.scene.enums import IntrinsicsSource, MotionType, PoseSource
from pivot_testbed.scene.model import Scene
from tests.export.scenes import FRAMES, without

OO = ExportCondition.parse("OO", "optimized")


def _splits(scene: Scene, condition: ExportCondition, roles: Roles) -> dict[str, str]:
    return {f.frame.id: f.split.value for f in plan_split(scene, condition, roles).frames}


def test_default_roles_are_bm1_style(scene: Scene) -> None:
    roles = resolve_roles(scene, Roles())
    assert roles.train == ("orbit_inward_low", "orbit_inward_mid", "traversal_forward_low")
    assert roles.eval == ("orbit_outward_low",) and roles.unused == ()
    assert roles.train_defaulted and roles.eval_defaulted
    assert "inward orbits" in roles.describe() and "every other trajectory" in roles.describe()


def test_default_training_falls_back_to_the_first_trajectory(scene: Scene) -> None:
    outward = scene.model_copy(update={"trajectories": [scene.trajectory("orbit_outward_low")]})
    assert resolve_roles(outward, Roles()).train == ("orbit_outward_low",)
    # A default training set leaves out what is listed to evaluate.
    roles = resolve_roles(scene, Roles(eval=("orbit_inward_low",)))
    assert roles.train == ("orbit_inward_mid", "traversal_forward_low")
    assert roles.unused == ("orbit_outward_low",)


def test_given_roles_leave_the_rest_unused(scene: Scene) -> None:
    roles = resolve_roles(
        scene, Roles(train=("traversal_forward_low", "orbit_inward_low"), eval=("orbit_outward_low",))
    )
    assert roles.train == ("orbit_inward_low", "traversal_forward_low")  # scene order
    assert roles.unused == ("orbit_inward_mid",) and not roles.train_defaulted


def test_bad_role_lists(scene: Scene) -> None:
    with pytest.raises(ValueError, match=r"unknown trajectory 'nope'.*has: orbit_inward_low, orbit_inward_mid"):
        resolve_roles(scene, Roles(train=("nope",)))
    with pytest.raises(ValueError, match="both to train and to evaluate: orbit_inward_low"):
        resolve_roles(scene, Roles(train=("orbit_inward_low",), eval=("orbit_inward_low", "orbit_outward_low")))
    with pytest.raises(ValueError, match="none is left to train"):
        resolve_roles(scene, Roles(eval=tuple(scene.trajectory_names)))


def test_every_frame_gets_one_split_and_counts_add_up(scene: Scene) -> None:
    plan = plan_split(scene, OO, Roles())
    assert len(plan.frames) == 4 * FRAMES
    counts = plan.counts()
    # example scene: orbit_inward_mid/0003 and orbit_outward_low/0000, 0001 are unregistered.
    assert counts["orbit_inward_mid"].dropped == 1 and counts["orbit_outward_low"].dropped == 2
    assert counts["orbit_outward_low"].unseen == FRAMES - 2 and counts["orbit_outward_low"].train == 0
    for c in counts.values():
        assert c.train + c.seen + c.unseen + c.dropped + c.skipped == c.frames == FRAMES
    # 10% of 8 usable frames rounds to one held-out frame per training trajectory.
    assert [counts[n].seen for n in plan.roles.train] == [1, 1, 1]


def test_fallback_measured_keeps_unregistered_frames_and_records_it(scene: Scene) -> None:
    condition = ExportCondition.parse("OO", "optimized", unregistered="fallback-measured")
    plan = plan_split(scene, condition, Roles())
    frame = next(f for f in plan.frames if f.frame.id == "orbit_inward_mid/0003")
    assert frame.split in (FrameSplit.TRAIN, FrameSplit.SEEN) and frame.fell_back
    assert frame.pose is not None and frame.pose.translation_source is PoseSource.MEASURED
    assert plan.counts()["orbit_outward_low"].fallback == 2
    assert sum(c.dropped for c in plan.counts().values()) == 0


def test_seeded_holdout_is_reproducible_and_depends_on_the_seed(scene: Scene) -> None:
    roles = Roles(holdout=Holdout(fraction=0.5), seed=3)
    first, again = _splits(scene, OO, roles), _splits(scene, OO, roles)
    assert first == again
    assert any(_splits(scene, OO, Roles(holdout=Holdout(fraction=0.5), seed=s)) != first for s in range(4, 8))
    assert sum(split == "seen" for split in first.values()) == 4 + 4 + 4  # round(0.5 * 8), round(0.5 * 7) = 4


def test_holdout_is_stable_across_conditions_with_the_same_usable_frames(scene: Scene) -> None:
    roles = Roles(holdout=Holdout(fraction=0.25), seed=1)
    measured = _splits(scene, ExportCondition.parse("MM", "calibrated"), roles)
    optimized = _splits(scene, ExportCondition.parse("OM", "optimized"), roles)
    fully_registered = ("orbit_inward_low", "traversal_forward_low")
    for frame_id, split in optimized.items():
        if frame_id.rsplit("/", 1)[0] in fully_registered:
            assert measured[frame_id] == split


def test_every_nth_usable_frame(scene: Scene) -> None:
    splits = _splits(scene, OO, Roles(holdout=Holdout(fraction=None, every=3)))
    seen = sorted(frame_id for frame_id, split in splits.items() if split == "seen")
    # usable positions 0, 3, 6; orbit_inward_mid lacks frame 3, so its usable frames are 0 1 2 4 5 6 7.
    assert [f for f in seen if f.startswith("orbit_inward_low/")] == [f"orbit_inward_low/000{i}" for i in (0, 3, 6)]
    assert [f for f in seen if f.startswith("orbit_inward_mid/")] == [f"orbit_inward_mid/000{i}" for i in (0, 4, 7)]


def test_max_frames_is_evenly_spaced_over_usable_frames(scene: Scene) -> None:
    assert evenly_spaced(8, 3) == [0, 4, 7] and evenly_spaced(5, None) == [0, 1, 2, 3, 4]
    assert evenly_spaced(5, 1) == [0] and evenly_spaced(3, 10) == [0, 1, 2]
    plan = plan_split(scene, OO, Roles(max_frames=3, holdout=Holdout(fraction=0.0)))
    counts = plan.counts()
    assert counts["orbit_inward_low"].train == 3 and counts["orbit_inward_low"].skipped == FRAMES - 3
    outward = [f.frame.id for f in plan.frames if f.split is FrameSplit.UNSEEN]
    assert outward == ["orbit_outward_low/0002", "orbit_outward_low/0005", "orbit_outward_low/0007"]


def test_unseen_budget_spares_training_and_held_out_frames(scene: Scene) -> None:
    full = plan_split(scene, OO, Roles()).counts()
    plan = plan_split(scene, OO, Roles(max_unseen_frames=3))
    counts = plan.counts()
    assert counts["orbit_inward_low"] == full["orbit_inward_low"]  # a training trajectory: untouched
    assert (
        counts["orbit_outward_low"].unseen == 3
        and counts["orbit_outward_low"].skipped == full["orbit_outward_low"].unseen - 3
    )
    outward = [f.frame.id for f in plan.frames if f.split is FrameSplit.UNSEEN]
    assert outward == ["orbit_outward_low/0002", "orbit_outward_low/0005", "orbit_outward_low/0007"]
    both = plan_split(scene, OO, Roles(max_frames=5, max_unseen_frames=2)).counts()
    assert both["orbit_outward_low"].unseen == 2 and both["orbit_inward_low"].skipped == FRAMES - 5
    with pytest.raises(ValueError, match="max_unseen_frames must be at least 1"):
        Roles(max_unseen_frames=0)


def test_eval_pose_condition_applies_to_seen_and_unseen_frames(scene: Scene) -> None:
    condition = ExportCondition.parse("MM", "calibrated", eval_poses="OO")
    plan = plan_split(scene, condition, Roles())
    for frame in plan.exported:
        assert frame.pose is not None
        expected = PoseSource.OPTIMIZED if frame.split.is_eval else PoseSource.MEASURED
        assert (frame.pose.translation_source, frame.pose.rotation_source) == (expected, expected)
    assert condition.code == "MM+eval:OO/calibrated"


def test_empty_training_set_is_an_error(scene: Scene) -> None:
    unregistered = scene.model_copy(
        update={
            "trajectories": [
                t.model_copy(
                    update={
                        "frames": [
                            f.model_copy(
                                update={
                                    "registered": False,
                                    "poses": {s: p for s, p in f.poses.items() if s is not PoseSource.OPTIMIZED},
                                }
                            )
                            for f in t.frames
                        ]
                    }
                )
                if t.metadata.motion_type is MotionType.TRAVERSAL
                else t
                for t in scene.trajectories
            ]
        }
    )
    with pytest.raises(ValueError, match=r"no training frame under pose condition OO.*traversal_forward_low \(0 of 8"):
        plan_split(unregistered, OO, Roles(train=("traversal_forward_low",)))
    # Falling back to measured poses makes it usable again.
    fallback = ExportCondition.parse("OO", "optimized", unregistered="fallback-measured")
    counts = plan_split(unregistered, fallback, Roles(train=("traversal_forward_low",))).counts()
    assert counts["traversal_forward_low"].train == FRAMES - 1
    assert counts["traversal_forward_low"].fallback == FRAMES


def test_a_condition_needing_a_missing_source_is_an_error(scene: Scene) -> None:
    real = without(scene, pose_source="true")
    with pytest.raises(ValueError, match=r"pose condition TT/TT needs true poses, which scene 'example' lacks"):
        plan_split(real, ExportCondition.parse("TT", "optimized"), Roles())
    with pytest.raises(ValueError, match="needs true poses"):
        plan_split(real, ExportCondition.parse("OO", "optimized", eval_poses="TM"), Roles())
    no_true = without(scene, intrinsics=IntrinsicsSource.TRUE)
    with pytest.raises(ValueError, match=r"intrinsics source 'true' missing for orbit_inward_low \(it has: calibrated"):
        plan_split(no_true, ExportCondition.parse("OO", "true"), Roles())


def test_bad_settings() -> None:
    with pytest.raises(ValueError, match=r"fraction must be in \[0, 1\)"):
        Holdout(fraction=1.0)
    with pytest.raises(ValueError, match="n >= 2"):
        Holdout(fraction=None, every=1)
    with pytest.raises(ValueError, match="either a fraction or every"):
        Holdout(fraction=0.1, every=8)
    with pytest.raises(ValueError, match="max_frames"):
        Roles(max_frames=0)
    with pytest.raises(ValueError, match="unknown intrinsics source 'exact'"):
        ExportCondition.parse("OO", "exact")
    with pytest.raises(ValueError, match="translation then rotation"):
        ExportCondition.parse("O", "optimized")
