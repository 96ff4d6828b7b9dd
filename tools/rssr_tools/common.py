"""Options shared by the `rssr` subcommands: the linkage geometry and the pose of frame {2}.

Both come from flags or from a TOML file (``--config``) with a ``[geometry]`` table (the fields
of :class:`rssr_core.Geometry`: l1, l2, l3 in m, offset1, offset2 in m, zero1, zero2 in rad,
direction1, direction2) and a ``[pose]`` table (x, y, z in m; alpha, beta, gamma in rad, or in
degrees with ``degrees = true``). Flags override the file, the file overrides the defaults:
the prototype of the paper (l1 = l2 = l3 = 0.25 m, Table 2) at its measured pose 1 (Table 3).
Unknown tables or keys are errors.
"""

from __future__ import annotations

import argparse
import math
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rssr_tools.cli import CommandError

if TYPE_CHECKING:
    from rssr_core import Geometry, Pose

# The prototype's nominal link lengths (m, Table 2) and the measured pose 1 (Table 3: m, rad).
DEFAULT_GEOMETRY: dict[str, float] = {"l1": 0.25, "l2": 0.25, "l3": 0.25}
DEFAULT_POSE: dict[str, float] = {
    "x": 0.044, "y": 0.108, "z": 0.147, "alpha": -2.984, "beta": 0.029, "gamma": 0.250,
}
POSE_KEYS = ("x", "y", "z", "alpha", "beta", "gamma")
POSE_METAVAR = tuple(key.upper() for key in POSE_KEYS)  # --pose X Y Z ALPHA BETA GAMMA
GEOMETRY_FLAGS = {
    "l1": "crank 1: distance of sphere S1 from axis z1",
    "l2": "crank 2: distance of sphere S2 from axis z2",
    "l3": "rod: distance between the sphere centres",
    "offset1": "position of S1 along z1",
    "offset2": "position of S2 along z2",
}


def add_linkage_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds --config, --l1 --l2 --l3 --offset1 --offset2, --pose and --deg."""
    group = parser.add_argument_group(
        "linkage",
        "geometry and pose; default: the paper's prototype (l = 0.25 m) at Table 3 pose 1",
    )
    group.add_argument("--config", type=Path, metavar="FILE",
                       help="TOML file with [geometry] and [pose] tables (flags override it)")
    for name, what in GEOMETRY_FLAGS.items():
        group.add_argument(f"--{name}", type=float, metavar="M", help=f"{what} (m)")
    group.add_argument("--pose", type=float, nargs=6, metavar=POSE_METAVAR,
                       help="pose of frame {2} in {1} (Eq. 14): x y z in m, angles in rad "
                            "(degrees with --deg)")
    group.add_argument("--deg", action="store_true", help="the angles of --pose are in degrees")


def _read_config(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as file:
            config = tomllib.load(file)
    except tomllib.TOMLDecodeError as exc:
        raise CommandError(f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(config) - {"geometry", "pose"})
    if unknown:
        raise CommandError(f"{path}: unknown tables or keys {unknown}; known: ['geometry', 'pose']")
    for table in ("geometry", "pose"):
        if table in config and not isinstance(config[table], dict):
            raise CommandError(f"{path}: [{table}] must be a table")
    return config


def _pose_from_table(table: dict[str, Any], source: str) -> dict[str, float]:
    unknown = sorted(set(table) - set(POSE_KEYS) - {"degrees"})
    if unknown:
        raise CommandError(f"{source}: unknown [pose] keys {unknown}; known: {[*POSE_KEYS, 'degrees']}")
    missing = [key for key in POSE_KEYS if key not in table]
    if missing:
        raise CommandError(f"{source}: [pose] needs all of {list(POSE_KEYS)}; missing {missing}")
    degrees = table.get("degrees", False)
    if not isinstance(degrees, bool):
        raise CommandError(f"{source}: [pose] degrees must be true or false")
    values: dict[str, float] = {}
    for key in POSE_KEYS:
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CommandError(f"{source}: [pose] {key} must be a number, got {value!r}")
        values[key] = math.radians(value) if degrees and key in POSE_KEYS[3:] else float(value)
    return values


def linkage_from_args(args: argparse.Namespace) -> tuple[Geometry, Pose]:
    """The geometry and pose the flags, the --config file and the defaults describe."""
    from rssr_core import Geometry, Pose

    geometry_values: dict[str, Any] = dict(DEFAULT_GEOMETRY)
    pose_values = dict(DEFAULT_POSE)
    if args.config is not None:
        config = _read_config(args.config)
        geometry_values.update(config.get("geometry", {}))
        if "pose" in config:
            pose_values = _pose_from_table(config["pose"], str(args.config))
    for name in GEOMETRY_FLAGS:
        if getattr(args, name) is not None:
            geometry_values[name] = getattr(args, name)
    if args.pose is not None:
        pose_values = dict(zip(POSE_KEYS, args.pose))
        if args.deg:
            for key in POSE_KEYS[3:]:
                pose_values[key] = math.radians(pose_values[key])
    geometry = Geometry.from_mapping(geometry_values)
    pose = Pose.from_params([pose_values[key] for key in POSE_KEYS])
    return geometry, pose


def linkage_summary(geometry: Geometry, pose: Pose) -> dict[str, Any]:
    """The geometry and pose as a JSON-ready mapping (m, rad; the pose parameters to 15
    significant digits, which drops the last-bit noise of the matrix round trip)."""
    from dataclasses import asdict

    return {"geometry": asdict(geometry),
            "pose": {key: float(f"{value:.15g}") for key, value in zip(POSE_KEYS, pose.params)}}
