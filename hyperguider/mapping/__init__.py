"""Mapping: the voxel map of a scene plus virtual obstacles, standable cells, weight maps."""

from hyperguider.mapping.actions import ACTION_LENGTHS as ACTION_LENGTHS
from hyperguider.mapping.actions import ACTIONS as ACTIONS
from hyperguider.mapping.actions import action_index as action_index
from hyperguider.mapping.grid import GridSpec as GridSpec
from hyperguider.mapping.obstacles import BoxObstacle as BoxObstacle
from hyperguider.mapping.obstacles import VoxelMap as VoxelMap
from hyperguider.mapping.obstacles import box_voxels as box_voxels
from hyperguider.mapping.obstacles import union_region as union_region
from hyperguider.mapping.standable import Standability as Standability
from hyperguider.mapping.standable import affected_region as affected_region
from hyperguider.mapping.standable import standable_cells as standable_cells
from hyperguider.mapping.standable import support_prior as support_prior
from hyperguider.mapping.standable import support_terrain as support_terrain
from hyperguider.mapping.voxels import NO_TERRAIN as NO_TERRAIN
from hyperguider.mapping.voxels import Region as Region
from hyperguider.mapping.voxels import VoxelGrid as VoxelGrid
from hyperguider.mapping.voxels import voxelize as voxelize
from hyperguider.mapping.voxels import voxelize_into as voxelize_into
from hyperguider.mapping.voxels import voxelize_meshes as voxelize_meshes
from hyperguider.mapping.weights import WEIGHTS_VERSION as WEIGHTS_VERSION
from hyperguider.mapping.weights import ActionWeights as ActionWeights
from hyperguider.mapping.weights import PositionWeights as PositionWeights
from hyperguider.mapping.weights import load_weights as load_weights
from hyperguider.mapping.weights import save_weights as save_weights
from hyperguider.mapping.weights import terrain_prior as terrain_prior
from hyperguider.mapping.weights import terrain_prior_arrays as terrain_prior_arrays
