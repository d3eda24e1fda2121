"""E57 (ASTM E2807) survey files: every scan of the file, each placed by its own pose.

A terrestrial survey is many set-ups of the scanner; the file keeps each set-up's points in
the scanner's frame with the pose (a unit quaternion and a translation) that registers it to
the others. pye57 reads the points (cartesian or spherical, invalid points left out) and
applies that pose, so the scans come out in the survey's common frame; the entry's placement
keys then put the whole survey into the scene.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hyperguider.scene._scan_formats import one_line, optional
from hyperguider.scene._schema import Context


def read(ctx: Context, path: str, file: Path, e: dict, voxel: float) -> tuple[np.ndarray, dict]:
    """All scans' points in the survey frame, and per scan its name, points and pose."""
    pye57 = optional(ctx, path, file, "pye57", "E57")
    key = f"{path}.file"
    try:
        survey = pye57.E57(str(file))
    except Exception as exc:  # libE57Format raises its E57Exception for bad files
        raise ctx.error(key, f"cannot read E57 {file}: {one_line(exc)}") from exc
    try:
        count = survey.scan_count
        if count == 0:
            raise ctx.error(key, f"E57 {file} holds no scans")
        clouds, scans = [], []
        for i in range(count):
            try:
                header = survey.get_header(i)
                data = survey.read_scan(i, transform=True, ignore_missing_fields=True)
                xyz = np.column_stack([data[f"cartesian{a}"] for a in "XYZ"])
            except KeyError as exc:
                raise ctx.error(
                    key, f"E57 {file}, scan {i}: no {exc.args[0]} field (no coordinates)"
                ) from None
            except Exception as exc:
                message = f"cannot read scan {i} of E57 {file}: {one_line(exc)}"
                raise ctx.error(key, message) from exc
            pose = header.has_pose()
            scans.append(
                {
                    "name": _name(header, i),
                    "points": len(xyz),
                    "rotation_wxyz": tuple(map(float, header.rotation)) if pose else (1, 0, 0, 0),
                    "translation": tuple(map(float, header.translation)) if pose else (0, 0, 0),
                }
            )
            clouds.append(np.asarray(xyz, dtype=np.float64))
    finally:
        survey.close()
    source = f"{count} E57 scan{'s' * (count > 1)}, each placed by its pose"
    return np.concatenate(clouds), {"format": "e57", "source": source, "scans": scans}


def _name(header, index: int) -> str:
    try:
        return str(header["name"].value())
    except Exception:  # the name is optional in E57
        return f"scan {index}"


__all__ = ["read"]
