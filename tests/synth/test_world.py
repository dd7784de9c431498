"""The procedural world: determinism, layout, terrain, obstacles, texture coordinates."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from pivot_testbed.synth.world import ObstacleKind, World, make_world


def test_same_seed_same_world(world: World) -> None:
    again = make_world(0)
    np.testing.assert_array_equal(again.mesh.vertices, world.mesh.vertices)
    np.testing.assert_array_equal(again.mesh.faces, world.mesh.faces)
    np.testing.assert_array_equal(again.face_material, world.face_material)
    np.testing.assert_array_equal(again.face_uv_offset, world.face_uv_offset)
    assert again.materials == world.materials
    assert again.lighting == world.lighting


def test_different_seeds_differ(world: World) -> None:
    other = make_world(1)
    assert [o.footprint_xy.tolist() for o in other.buildings] != [o.footprint_xy.tolist() for o in world.buildings]
    assert other.materials != world.materials
    assert not np.allclose(other.terrain.heights_m, world.terrain.heights_m)


@pytest.mark.parametrize("size_m", [40.0, 80.0])
def test_size_sets_the_layout_scale(size_m: float) -> None:
    sized = make_world(3, size_m=size_m)
    assert sized.radius_m == size_m / 2
    np.testing.assert_allclose(sized.bounds[:, :2], [[-1.25 * size_m] * 2, [1.25 * size_m] * 2])
    for obstacle in sized.obstacles:
        assert np.hypot(*obstacle.footprint_xy.T).max() < sized.radius_m, obstacle.name


def test_layout_has_every_kind_of_object(world: World) -> None:
    kinds = {o.kind for o in world.obstacles}
    assert kinds == set(ObstacleKind)
    assert len(world.buildings) >= 5
    assert len({m.name for m in world.materials}) == len(world.materials)
    assert world.face_material.shape == (len(world.mesh.faces),)
    assert world.face_material.max() == len(world.materials) - 1


def test_obstacles_do_not_overlap(world: World) -> None:
    for i, a in enumerate(world.obstacles):
        for b in world.obstacles[i + 1 :]:
            # Separated if some footprint corner set lies wholly outside the other's edge lines.
            assert (a.outside_distance_m(b.footprint_xy).min() > 0) or (b.outside_distance_m(a.footprint_xy).min() > 0)


def test_origin_is_the_scene_centre_on_the_ground(world: World) -> None:
    np.testing.assert_array_equal(world.centre, [0.0, 0.0, 0.0])
    assert world.height_at(0.0, 0.0) == 0.0


def test_height_at_lies_exactly_on_the_terrain_mesh(world: World) -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform(-70.0, 70.0, size=(3000, 2))
    ground = next(i for i, m in enumerate(world.materials) if m.name == "ground")
    ground_faces = np.flatnonzero(world.face_material == ground)
    terrain = trimesh.Trimesh(world.mesh.vertices, world.mesh.faces[ground_faces], process=False)
    origins = np.column_stack([xy, np.full(len(xy), 500.0)])
    hits, rays, _ = terrain.ray.intersects_location(
        origins, np.tile([0.0, 0.0, -1.0], (len(xy), 1)), multiple_hits=False
    )
    np.testing.assert_allclose(world.height_at(xy[rays, 0], xy[rays, 1]), hits[:, 2], atol=1e-4)
    assert len(rays) == len(xy)


def test_terrain_rises_into_hills_beyond_the_scene(world: World) -> None:
    angles = np.linspace(0.0, 2.0 * np.pi, 36, endpoint=False)
    inner = world.height_at(20.0 * np.cos(angles), 20.0 * np.sin(angles))
    outer = world.height_at(70.0 * np.cos(angles), 70.0 * np.sin(angles))
    assert np.abs(inner).max() < 4.0
    assert outer.mean() > inner.mean() + 4.0


def test_is_free_keeps_clear_of_buildings_and_ground(world: World) -> None:
    building = world.buildings[1]
    centre = building.footprint_xy.mean(axis=0)
    inside = np.append(centre, (building.base_z + building.top_z) / 2)
    above = np.append(centre, building.top_z + 5.0)
    underground = np.array([0.0, 0.0, -1.0])
    high = np.array([0.0, 0.0, 60.0])
    assert world.is_free(np.stack([inside, above, underground, high]), clearance_m=2.0).tolist() == [
        False,
        True,
        False,
        True,
    ]
    assert not world.is_free(np.append(centre, building.top_z + 1.0)[None], clearance_m=2.0)[0]


def test_texture_axes_are_orthonormal_and_in_the_face_plane(world: World) -> None:
    axes = world.face_uv_axes
    normals = world.mesh.face_normals
    np.testing.assert_allclose(np.linalg.norm(axes, axis=2), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.einsum("fi,fi->f", axes[:, 0], axes[:, 1]), 0.0, atol=1e-9)
    ground = next(i for i, m in enumerate(world.materials) if m.name == "ground")
    walls = world.face_material != ground  # the terrain maps east and north straight down instead
    np.testing.assert_allclose(np.einsum("fki,fi->fk", axes[walls], normals[walls]), 0.0, atol=1e-9)
    # On vertical faces v points down (image rows), u is horizontal.
    vertical = np.abs(normals[:, 2]) < 1e-6
    assert np.all(axes[vertical, 1, 2] < -0.999) and np.allclose(axes[vertical, 0, 2], 0.0)


def test_parallel_walls_read_different_texture_coordinates(world: World) -> None:
    """Opposite walls of a building share axes up to sign but not offsets: no two planes sample alike."""
    vertical = np.flatnonzero(np.abs(world.mesh.face_normals[:, 2]) < 1e-6)
    offsets = np.round(world.face_uv_offset[vertical], 6)
    planes = np.round(np.column_stack([world.mesh.face_normals[vertical], offsets]), 6)
    # Each distinct plane (normal + offset) is one wall quad of two triangles; offsets never repeat across planes.
    distinct_planes = np.unique(planes, axis=0)
    assert len(np.unique(distinct_planes[:, 3:], axis=0)) == len(distinct_planes)
