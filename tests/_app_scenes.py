"""A tiny scene for the app tests: plans in ~0.1 s and renders fast in software WebGL."""

from hyperguider.scene import scene_from_dict


def tiny_scene(name: str = "tiny", goal_y: float = 0.0):
    return scene_from_dict(
        {
            "scene": {
                "name": name,
                "description": "tiny test scene",
                "voxel_size": 0.05,
                "robot": "go1",
                "ground": {"min": [-0.8, -0.8], "max": [1.8, 0.8], "terrain": "concrete"},
                "start": {"position": [-0.4, 0.0, 0.28], "yaw_deg": 0.0},
                "goal": {"position": [1.4, goal_y, 0.28], "yaw_deg": 0.0},
            },
            "box": [
                {
                    "name": "step",
                    "center": [0.5, 0.55, 0.05],
                    "size": [0.4, 0.5, 0.1],
                    "terrain": "wood",
                }
            ],
        },
        source="<test>",
        base_dir=None,
    )
