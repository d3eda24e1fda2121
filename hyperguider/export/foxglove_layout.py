"""A Foxglove layout for the MCAP export, built with the SDK's layout classes (so its JSON is
what Foxglove imports): a 3D panel showing the scene, obstacles, footholds, weights, both paths
and the robot walking, a Plot of the learning metrics per iteration and a Plot of the joint
angles over the walk. docs/foxglove-layout.json is this layout; docs/foxglove.md explains it."""

from __future__ import annotations

import json

from ._plan import FRAME, require


def foxglove_layout() -> dict:
    """The layout as a JSON-able dict (Foxglove: Layouts → Import from file)."""
    fl = require("foxglove.layouts", "The Foxglove layout")
    three_d = fl.ThreeDeePanel(
        title="walk",
        config=fl.ThreeDeeConfig(
            follow_tf=FRAME,
            follow_mode="follow-none",
            scene=fl.BaseRendererSceneSettings(
                transforms=fl.BaseRendererTransforms(show_label=False, axis_size=0.0)
            ),
            topics={
                "/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                "/obstacles": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                "/footholds": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                "/robot": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                "/weights": fl.BaseRendererPointCloudTopicSettings(
                    visible=True, color_mode="rgba-fields", point_shape="cube", cube_size=0.05
                ),
                "/global_path": fl.BaseRendererPosesTopicSettings(
                    visible=True, type="line", line_width=0.02, gradient=("#3070ff", "#3070ff")
                ),
                "/local_path": fl.BaseRendererPosesTopicSettings(
                    visible=True, type="line", line_width=0.01, gradient=("#ff3030", "#ff3030")
                ),
            },
        ),
    )
    metrics = fl.PlotPanel(
        title="learning per iteration",
        config=fl.PlotConfig(
            x_axis_val="custom",
            x_axis_path=fl.PlotXAxisPath(value="/hyperguider/iterations.index", enabled=True),
            x_axis_label="iteration",
            paths=[
                fl.PlotSeries(
                    value="/hyperguider/iterations.requests", label="requests", enabled=True
                ),
                fl.PlotSeries(value="/hyperguider/iterations.time_s", label="time s", enabled=True),
                fl.PlotSeries(
                    value="/hyperguider/iterations.position_weights",
                    label="positional weights",
                    enabled=True,
                ),
            ],
            show_legend=True,
        ),
    )
    joints = fl.PlotPanel(
        title="joint angles (rad)",
        config=fl.PlotConfig(
            x_axis_val="timestamp",
            paths=[
                fl.PlotSeries(value=f"/joint_states.joints[{i}].position", enabled=True)
                for i in range(3)
            ],
            show_legend=True,
        ),
    )
    layout = fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=2, content=three_d),
                fl.SplitItem(
                    proportion=1,
                    content=fl.SplitContainer(
                        direction="column",
                        items=[fl.SplitItem(content=metrics), fl.SplitItem(content=joints)],
                    ),
                ),
            ],
        )
    )
    return json.loads(layout.to_json())
