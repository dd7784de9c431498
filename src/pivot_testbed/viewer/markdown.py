"""The text of the viewer's panels as Markdown (GitHub tables), from the plain data of `tables` and `layers`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pivot_testbed.geometry.errors import POSE_ERROR_FIELDS
from pivot_testbed.viewer.tables import SceneRow, TrajectoryRow, format_number


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def scene_table(name: str, row: SceneRow) -> str:
    """The PIVOT v1 scene statistics: frames, registered, %, sparse points, AABB diagonal, reprojection error."""
    origin = "stored scene statistics" if row.stored else "computed by the viewer (the scene stores no statistics)"
    body = _table(
        ["statistic", "value"],
        [
            ["frames", f"{row.frames:,}"],
            ["registered", f"{row.registered:,}"],
            ["registered %", format_number(100.0 * row.registration_rate, 1, "%")],
            ["sparse points", "–" if row.sparse_points is None else f"{row.sparse_points:,}"],
            ["AABB diagonal", format_number(row.aabb_diagonal_m, 2, "m")],
            ["mean reprojection error", format_number(row.mean_reprojection_error_px, 3, "px")],
        ],
    )
    return f"**Scene `{name}`**\n\n{body}\n\n_{origin}_"


def trajectory_table(rows: Sequence[TrajectoryRow]) -> str:
    """Per trajectory: frames, registration, field of view, mean measured-vs-optimized errors."""

    def fov(row: TrajectoryRow) -> str:
        if row.field_of_view_deg is None:
            return "–"
        return f"{row.field_of_view_deg[0]:.1f}×{row.field_of_view_deg[1]:.1f}°"

    return "**Trajectories** (errors: measured vs optimized, means)\n\n" + _table(
        ["trajectory", "frames", "reg.", "FOV", "t (m)", "r (°)", "tilt (°)", "heading (°)"],
        [
            [
                r.name,
                f"{r.frames:,}",
                f"{r.registered:,} ({100.0 * r.registration_rate:.0f}%)",
                fov(r),
                format_number(r.mean_translation_error_m, 2),
                format_number(r.mean_rotation_error_deg, 2),
                format_number(r.mean_tilt_error_deg, 2),
                format_number(r.mean_heading_error_deg, 2),
            ]
            for r in rows
        ],
    )


def _or_dash(value: object) -> str:
    return "–" if value is None else str(value)


def _vector(values: Sequence[float], digits: int) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in values) + ")"


def frame_markdown(details: dict[str, Any]) -> str:
    """A clicked frame (`layers.frame_details`): ids, time, raw readings, poses by source, errors."""
    registered = "registered" if details["registered"] else "**not registered** (measured pose only)"
    lines = [
        f"**Frame `{details['id']}`** ({registered})",
        "",
        f"trajectory `{details['trajectory']}`, index {details['index']}",
        "",
        f"image `{details['image']}`, timestamp {details['timestamp'] or '–'}",
        "",
        f"source `{details['source_file'] or '–'}`, source index {_or_dash(details['source_index'])}, "
        f"source time {format_number(details['source_time_s'], 3, 's')}",
    ]
    poses = details["poses"]
    if poses:
        lines += [
            "",
            _table(
                ["pose", "centre E, N, U (m)", "yaw, pitch, roll (°)"],
                [
                    [source, _vector(p["position_m"], 2), _vector(p["yaw_pitch_roll_deg"], 2)]
                    for source, p in poses.items()
                ],
            ),
        ]
    errors = details["errors"]
    if errors is not None:
        lines += [
            "",
            f"**Errors** ({errors['compared']} vs {errors['reference']})",
            "",
            _table(["error", "value"], [[name, format_number(errors.get(name), 3)] for name in POSE_ERROR_FIELDS]),
        ]
    if details["raw"]:
        lines += [
            "",
            "**Raw readings**",
            "",
            _table(["reading", "value"], [[key, str(value)] for key, value in details["raw"].items()]),
        ]
    return "\n".join(lines)


def problems_markdown(problems: Sequence[str]) -> str:
    """What the viewer shows without, one bullet each."""
    if not problems:
        return "_no problems_"
    return "**Shown without**\n\n" + "\n".join(f"- {p}" for p in problems)
