"""Scenes: TOML files (plus standard mesh files) describing a robot's world as world-frame
meshes labelled with terrain classes, with default start/goal poses. See docs/scenes.md."""

from hyperguider.scene._checks import UpEvidence as UpEvidence
from hyperguider.scene._checks import units_guess as units_guess
from hyperguider.scene._checks import up_axis_guess as up_axis_guess
from hyperguider.scene._checks import up_evidence as up_evidence
from hyperguider.scene._load import file_scene as file_scene
from hyperguider.scene._load import list_scenes as list_scenes
from hyperguider.scene._load import load_scene as load_scene
from hyperguider.scene._load import scene_from_dict as scene_from_dict
from hyperguider.scene._model import DEFAULT_TERRAINS as DEFAULT_TERRAINS
from hyperguider.scene._model import OperatorBox as OperatorBox
from hyperguider.scene._model import Scene as Scene
from hyperguider.scene._model import SceneMesh as SceneMesh
from hyperguider.scene._model import Terrain as Terrain
from hyperguider.scene._query import first_hit as first_hit
from hyperguider.scene._query import top_below as top_below

__all__ = [
    "DEFAULT_TERRAINS",
    "OperatorBox",
    "Scene",
    "SceneMesh",
    "Terrain",
    "UpEvidence",
    "list_scenes",
    "load_scene",
    "file_scene",
    "first_hit",
    "scene_from_dict",
    "top_below",
    "units_guess",
    "up_axis_guess",
    "up_evidence",
]
