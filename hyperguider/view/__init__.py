"""What the front ends and exports draw, computed once: colour scales, the voxel map's visible
cells and terrain colours, footholds, and the robot as meshes per moving body.

Plain functions of core data (scene, voxel grids, local-path states, the robot); no viser, no
websockets. `app` (the desktop) and `xr` (the headset) both import this and never each other."""

from .colormap import STOPS as STOPS
from .colormap import colormap as colormap
from .colormap import legend_html as legend_html
from .footholds import foothold_points as foothold_points
from .footholds import footholds as footholds
from .robot_meshes import RobotMeshes as RobotMeshes
from .robot_meshes import joint_permutation as joint_permutation
from .robot_meshes import robot_meshes as robot_meshes
from .voxels import surface_cells as surface_cells
from .voxels import voxel_colors as voxel_colors
from .voxels import voxel_palette as voxel_palette

__all__ = [
    "STOPS",
    "RobotMeshes",
    "colormap",
    "foothold_points",
    "footholds",
    "joint_permutation",
    "legend_html",
    "robot_meshes",
    "surface_cells",
    "voxel_colors",
    "voxel_palette",
]
