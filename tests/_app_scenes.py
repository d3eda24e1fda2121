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


def indoor_scene(cut_above: float | None = 1.0):
    """Two small rooms under a ceiling: 2.3 m walls, a door between them, a ceiling slab at
    2.4 m. From above the path is hidden unless the view cuts the scene away."""

    def wall(name, center, size):
        return {"name": name, "center": center, "size": size, "terrain": "wood"}

    scene = {
        "name": "indoor",
        "description": "two rooms under a ceiling (test scene)",
        "voxel_size": 0.05,
        "robot": "go1",
        "ground": {"min": [-1.5, -1.0], "max": [1.5, 1.0], "terrain": "concrete"},
        "start": {"position": [-0.9, 0.0, 0.28], "yaw_deg": 0.0},
        "goal": {"position": [0.9, 0.0, 0.28], "yaw_deg": 0.0},
    }
    if cut_above is not None:
        scene["cut_above"] = cut_above
    return scene_from_dict(
        {
            "scene": scene,
            "box": [
                wall("north", [0.0, 1.05, 1.15], [3.2, 0.1, 2.3]),
                wall("south", [0.0, -1.05, 1.15], [3.2, 0.1, 2.3]),
                wall("west", [-1.55, 0.0, 1.15], [0.1, 2.0, 2.3]),
                wall("east", [1.55, 0.0, 1.15], [0.1, 2.0, 2.3]),
                # The middle wall, with a 0.6 m door at y in [-0.3, 0.3].
                wall("middle-n", [0.0, 0.65, 1.15], [0.1, 0.7, 2.3]),
                wall("middle-s", [0.0, -0.65, 1.15], [0.1, 0.7, 2.3]),
                {"name": "ceiling", "center": [0.0, 0.0, 2.4], "size": [3.2, 2.2, 0.1]},
            ],
        },
        source="<test>",
        base_dir=None,
    )
