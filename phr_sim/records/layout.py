"""The Foxglove layout of a run's MCAP log, built from the Foxglove SDK's layout types.

``docs/foxglove_layout.json`` is :func:`layout_json` as written by
``python -m phr_sim.records.layout > docs/foxglove_layout.json`` (a test checks the two agree):
the 3D panel following the trunk above the stage and valve log on the left; on the right tabs
of joint angles (all twelve, and each leg's twin against the prediction), chamber pressures per
leg (measured and commanded), and the trunk's position and velocity.
"""

from __future__ import annotations

import json

import foxglove.layouts as fl

from phr_sim.records.mcap import TOPICS, TRUNK_FRAME
from phr_sim.robot import actions

#: Line colours of the legs' two joints (thigh, shank) and of the chambers' two sides (cap, rod).
_COLOURS = ("#1f77b4", "#d62728")


def _joint(topic: str, name: str, field: str = "position") -> str:
    """The message path of one joint's ``field`` in a ``foxglove.JointStates`` topic."""
    return f'{topic}.joints[:]{{name=="{name}"}}.{field}'


def chamber_names() -> list[str]:
    """The chambers in the twin's order (``/phr/cylinders`` entries): legs x joints x chambers."""
    return [f"{leg}_{joint}_{c}" for leg in actions.LEGS for joint in actions.JOINTS for c in actions.CHAMBERS]


def _plot(title: str, series: list[fl.PlotSeries], y_label: str) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=series, show_legend=True, legend_display="floating",
                                                           y_axis_label=y_label, is_synced=True))


def _joint_plots() -> fl.TabContainer:
    everything = [fl.PlotSeries(value=_joint(TOPICS["joints"], f"{leg}_{j}"), label=f"{leg}_{j}", enabled=True)
                  for leg in actions.LEGS for j in actions.JOINTS]
    tabs = [fl.TabItem(title="all", content=_plot("joint angles [rad]", everything, "rad"))]
    for leg in actions.LEGS:
        series = []
        for joint, colour in zip(actions.JOINTS, _COLOURS):
            name = f"{leg}_{joint}"
            series.append(fl.PlotSeries(value=_joint(TOPICS["joints"], name), label=f"{name} twin", color=colour, enabled=True))
            series.append(fl.PlotSeries(value=_joint(TOPICS["prediction"], name), label=f"{name} prediction",
                                        color=colour, line_style="dashed", enabled=True))
        tabs.append(fl.TabItem(title=leg, content=_plot(f"{leg}: twin and prediction [rad]", series, "rad")))
    return fl.TabContainer(tabs=tabs)


def _pressure_plots() -> fl.TabContainer:
    index = {name: i for i, name in enumerate(chamber_names())}
    tabs = []
    for leg in actions.LEGS:
        series = []
        for joint in actions.JOINTS:
            for chamber, colour in zip(actions.CHAMBERS, _COLOURS):
                name = f"{leg}_{joint}_{chamber}"
                i = index[name]
                style = "solid" if joint == actions.JOINTS[0] else "dotted"
                series.append(fl.PlotSeries(value=f"{TOPICS['cylinders']}.pressure_Pa[{i}]", label=f"{name} measured",
                                            color=colour, line_style=style, enabled=True))
                series.append(fl.PlotSeries(value=f"{TOPICS['cylinders']}.command_Pa[{i}]", label=f"{name} command",
                                            color=colour, line_style="dashed", line_interpolation="step", enabled=True))
        tabs.append(fl.TabItem(title=leg, content=_plot(f"{leg}: chamber pressure [Pa]", series, "Pa")))
    return fl.TabContainer(tabs=tabs)


def _trunk_plots() -> fl.SplitContainer:
    trunk = TOPICS["trunk"]
    position = [fl.PlotSeries(value=f"{trunk}.pose.position.{a}", label=a, enabled=True) for a in "xyz"]
    velocity = [fl.PlotSeries(value=f"{trunk}.linear_velocity.{a}", label=f"v{a} (trunk frame)", enabled=True) for a in "xyz"]
    return fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=_plot("trunk position in world [m]", position, "m")),
        fl.SplitItem(content=_plot("trunk velocity [m/s]", velocity, "m/s"))])


def foxglove_layout() -> fl.Layout:
    """The layout for a run's log (topics of :data:`phr_sim.records.mcap.TOPICS`)."""
    three_d = fl.ThreeDeePanel(title="robot", config=fl.ThreeDeeConfig(
        follow_tf=TRUNK_FRAME, follow_mode="follow-position",
        camera_state=fl.ThreeDeeCameraState(distance=3.0, perspective=True, phi=60, theta_offset=45),
        topics={TOPICS["scene"]: fl.BaseRendererSceneUpdateTopicSettings(visible=True)}))
    log = fl.LogPanel(title="stages and valves", config=fl.LogConfig(topic_to_render=TOPICS["events"], show_name=True))
    left = fl.SplitContainer(direction="column", items=[fl.SplitItem(proportion=3, content=three_d),
                                                        fl.SplitItem(proportion=1, content=log)])
    right = fl.TabContainer(tabs=[fl.TabItem(title="joints", content=_joint_plots()),
                                  fl.TabItem(title="pressures", content=_pressure_plots()),
                                  fl.TabItem(title="trunk", content=_trunk_plots())])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[fl.SplitItem(proportion=3, content=left),
                                                                       fl.SplitItem(proportion=2, content=right)]))


def layout_json() -> str:
    """:func:`foxglove_layout` as the text of ``docs/foxglove_layout.json`` (indented, a final newline)."""
    return json.dumps(json.loads(foxglove_layout().to_json()), indent=2) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
