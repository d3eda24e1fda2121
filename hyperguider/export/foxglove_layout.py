"""A Foxglove layout for the MCAP export and the live view, in the form the app itself
exports and *Layouts → Import from file* reads back: `configById` (panel id → config),
`globalVariables`, `userNodes`, `linkedGlobalVariables`, `playbackConfig` and `layout`, the
split tree of panel ids (`first`, `second`, `direction`, `splitPercentage`). Checked against
foxglove/studio's sources: the layout browser's import (`JSON.parse` of the file taken as the
layout data, components/LayoutBrowser/index.tsx), the default layout
(providers/CurrentLayoutProvider/defaultLayout.ts) and the 3D panel's `RendererConfig`
(panels/ThreeDeeRender/Renderer.ts), where a topic is subscribed only once its `visible` is
set, so every channel is listed here with `visible: true` (SceneUpdate and PosesInFrame topics
otherwise start hidden). docs/foxglove-layout.json is this layout; docs/foxglove.md explains it."""

from __future__ import annotations

from ._plan import FRAME, check_prefix, prefixed_topic

THREE_D = "3D!hyperguider"
METRICS = "Plot!iterations"
JOINTS = "Plot!joints"


def foxglove_layout(frame_prefix: str = "") -> dict:
    """The layout as a JSON-able dict; `frame_prefix` as given to the export or live view."""
    prefix = check_prefix(frame_prefix)

    def t(topic: str) -> str:
        return prefixed_topic(prefix, topic)

    line = {"visible": True, "type": "line", "lineWidth": 0.02}
    three_d = {
        "followTf": FRAME,
        "followMode": "follow-none",
        "scene": {"transforms": {"showLabel": False, "editable": False}},
        "transforms": {},
        "topics": {
            t("/scene"): {"visible": True},
            t("/obstacles"): {"visible": True},
            t("/footholds"): {"visible": True},
            t("/robot"): {"visible": True},
            t("/weights"): {
                "visible": True,
                "colorMode": "rgba-fields",
                "pointShape": "cube",
                "cubeSize": 0.05,
            },
            t("/global_path"): {**line, "gradient": ["#3070ff", "#3070ff"]},
            t("/local_path"): {**line, "lineWidth": 0.01, "gradient": ["#ff3030", "#ff3030"]},
        },
        "layers": {},
    }
    iterations = t("/hyperguider/iterations")
    metrics = {
        "title": "learning per iteration",
        "paths": [
            {"value": f"{iterations}.{field}", "enabled": True, "label": label}
            for field, label in (
                ("requests", "requests"),
                ("time_s", "time s"),
                ("position_weights", "positional weights"),
            )
        ],
        "xAxisVal": "custom",
        "xAxisPath": {"value": f"{iterations}.index", "enabled": True},
        "showLegend": True,
        "legendDisplay": "floating",
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "isSynced": False,
    }
    joints = {
        "title": "joint angles (rad)",
        "paths": [
            {
                "value": f"{t('/joint_states')}.joints[{i}].position",
                "enabled": True,
                "timestampMethod": "receiveTime",
            }
            for i in range(3)
        ],
        "xAxisVal": "timestamp",
        "showLegend": True,
        "legendDisplay": "floating",
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "isSynced": True,
    }
    return {
        "configById": {THREE_D: three_d, METRICS: metrics, JOINTS: joints},
        "globalVariables": {},
        "userNodes": {},
        "linkedGlobalVariables": [],
        "playbackConfig": {"speed": 1},
        "layout": {
            "first": THREE_D,
            "second": {"first": METRICS, "second": JOINTS, "direction": "column"},
            "direction": "row",
            "splitPercentage": 66,
        },
    }
