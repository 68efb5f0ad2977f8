"""docs/foxglove/modquad.json (the Foxglove layout of the README) against a bag of run_flight.sh.

The layout is checked as Foxglove reads an imported layout: every panel of the mosaic tree (tabs
included) has its config and every config is placed; then every message path a panel or a user
script names is resolved -- topic, fields, array indices, ``{key=="..."}`` filters, the
``.@rpy`` / ``.@degrees`` functions -- on the messages of a bag that ``ros2_ws/run_flight.sh``
records (case1, 30 modules, so modules 1-8 exist). A plotted path must end in a number, a state
transition in a number or a string.

The /diagnostics part (flight phase, allocation status, governor scale: DESIGN amendment L) is
checked once the controller publishes /diagnostics: while the bag has no such topic that test
is skipped with the reason, and from then on every key the layout names must be in the bag.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from pathlib import Path
import re
import subprocess

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

from rosbags.typesys import get_typestore, Stores  # noqa: E402

from modquad_sim.bag_io import open_bag  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
LAYOUT = REPO / "docs" / "foxglove" / "modquad.json"
DIAGNOSTICS = "/diagnostics"
#: The fields each user script of the layout reads from its inputs (checked in the bag, and
#: named in the script's source so the two cannot drift apart).
SCRIPT_READS = {
    "modquad_thrust_use": ["/module_states.thrust", "/module_states.available_max_thrust"],
    "modquad_flight": [
        '/diagnostics.status[:].values[:]{key=="governor_scale"}.value',
        '/diagnostics.status[:].values[:]{key=="governor_min_scale"}.value',
    ],
}
#: Panels whose paths must end in numbers, and those that also take strings.
NUMERIC_PANELS = ("Plot",)
STATE_PANELS = ("StateTransitions",)
#: Messages per topic a path is tried on (the newest ones).
MESSAGES_TRIED = 50


def layout() -> dict:
    return json.loads(LAYOUT.read_text())


def placed_panels(node) -> list[str]:
    """Panel ids of a mosaic tree (a panel id, or {first, second, direction, ...})."""
    if isinstance(node, str):
        return [node]
    return placed_panels(node["first"]) + placed_panels(node["second"])


def all_placed(data: dict) -> list[str]:
    """Every panel id placed in the layout, the panels inside Tab panels included."""
    found, stack = [], placed_panels(data["layout"])
    while stack:
        panel = stack.pop()
        found.append(panel)
        if panel.startswith("Tab!"):
            for tab in data["configById"][panel]["tabs"]:
                stack += placed_panels(tab["layout"])
    return found


def scripts(data: dict) -> dict[str, dict]:
    """``{name: {"source", "inputs", "output", "fields"}}`` of the layout's user scripts."""
    result = {}
    for node in data["userNodes"].values():
        source = node["sourceCode"]
        inputs = re.search(r"export const inputs = \[([^\]]*)\]", source)
        output = re.search(r'export const output = "([^"]+)"', source)
        fields = re.search(r"type Output = \{([^}]*)\}", source)
        assert inputs and output and fields, f"user script {node['name']} lacks its exports"
        result[node["name"]] = {
            "source": source,
            "inputs": re.findall(r'"([^"]+)"', inputs.group(1)),
            "output": output.group(1),
            "fields": re.findall(r"(\w+)\??:", fields.group(1)),
        }
    return result


def panel_paths(data: dict) -> list[tuple[str, str]]:
    """(panel id, message path) of every path a placed panel names."""
    paths = []
    for panel in all_placed(data):
        config = data["configById"][panel]
        kind = panel.partition("!")[0]
        if kind in NUMERIC_PANELS + STATE_PANELS:
            paths += [(panel, p["value"]) for p in config["paths"]]
        elif kind == "3D":
            paths += [(panel, topic) for topic in config["topics"]]
        elif kind == "DiagnosticSummary":
            paths.append((panel, config["topicToRender"]))
    return paths


# ---------------------------------------------------------------- message paths
TOKEN = re.compile(
    r"\.(?P<name>@?\w+)"
    r"|\[(?P<index>-?\d+)\]"
    r"|\[(?P<slice>:)\]"
    r"|\{(?P<key>\w+)==(?P<literal>\"[^\"]*\"|'[^']*'|[^}]+)\}"
)


def split_path(path: str) -> tuple[str, list[re.Match]]:
    """(topic, tokens) of a message path; raises ValueError on syntax this checker lacks."""
    topic = re.match(r"/[\w/]+", path)
    assert topic, f"{path!r} does not start with a topic"
    rest, tokens = path[topic.end() :], []
    while rest:
        token = TOKEN.match(rest)
        if token is None:
            raise ValueError(f"{path!r}: cannot parse {rest!r}")
        tokens.append(token)
        rest = rest[token.end() :]
    return topic.group(0), tokens


def rpy(q) -> dict[str, float]:
    """Foxglove's .@rpy: XYZ (intrinsic) Euler angles of a quaternion, rad."""
    x, y, z, w = (float(getattr(q, k)) for k in "xyzw")
    return {
        "roll": math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
        "pitch": math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))),
        "yaw": math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
    }


def field(value, name: str):
    if isinstance(value, dict):
        return value[name]
    if not hasattr(value, name):
        raise KeyError(name)
    return getattr(value, name)


def resolve(message, tokens: list[re.Match]) -> list:
    """The values a message path's tokens give on one decoded message (empty: nothing)."""
    values = [message]
    for token in tokens:
        if token["name"] == "@rpy":
            values = [rpy(v) for v in values]
        elif token["name"] == "@degrees":
            values = [math.degrees(float(v)) for v in values]
        elif token["name"]:
            values = [field(v, token["name"]) for v in values]
        elif token["index"]:
            index = int(token["index"])
            values = [v[index] for v in values if -len(v) <= index < len(v)]
        elif token["slice"]:
            values = [item for v in values for item in v]
        else:
            literal = token["literal"].strip("\"'")
            values = [v for v in values if str(field(v, token["key"])) == literal]
    return values


def is_number(value) -> bool:
    """A value a Plot draws: a real number (numpy scalars of numeric arrays included)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


# ---------------------------------------------------------------- the bag
@pytest.fixture(scope="module")
def flight_bag(tmp_path_factory) -> dict[str, list]:
    """``{topic: newest decoded messages}`` of a bag run_flight.sh writes (case1, 4 s)."""
    out = tmp_path_factory.mktemp("flight")
    env = dict(os.environ, MODQUAD_FLIGHT_DIR=str(out))
    env["MODQUAD_DEMO_DOMAIN_ID"] = os.environ.get("ROS_DOMAIN_ID", "")
    result = subprocess.run(
        ["bash", str(REPO / "ros2_ws" / "run_flight.sh"), "case1", "six_dof", "4"],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    (bag,) = sorted(out.glob("bag_*"))
    messages: dict[str, list] = {}
    with open_bag(bag) as reader:
        for connection in reader.connections:
            raws = [raw for _, _, raw in reader.messages(connections=[connection])]
            messages[connection.topic] = [
                reader.deserialize(raw, connection.msgtype) for raw in raws[-MESSAGES_TRIED:]
            ]
    return messages


def unresolved(path: str, messages: dict[str, list], kind: str, outputs: dict) -> str | None:
    """Why ``path`` does not resolve in the bag (None when it does)."""
    topic, tokens = split_path(path)
    if topic in outputs:  # a user script's output: its Output type must have the field
        name = tokens[0]["name"] if tokens else None
        if name not in outputs[topic]["fields"]:
            return f"{path}: {outputs[topic]['name']} outputs no field {name!r}"
        return None
    if topic not in messages or not messages[topic]:
        return f"{path}: no {topic} in the bag"
    for message in reversed(messages[topic]):
        try:
            values = resolve(message, tokens)
        except (KeyError, TypeError) as error:
            return f"{path}: no field {error} in {topic}"
        if not values:
            continue
        if kind in NUMERIC_PANELS and not all(is_number(v) for v in values):
            return f"{path}: not a number ({values[0]!r})"
        if kind in STATE_PANELS and not all(is_number(v) or isinstance(v, str) for v in values):
            return f"{path}: neither a number nor a string ({values[0]!r})"
        return None
    return f"{path}: resolves to nothing in the {len(messages[topic])} newest {topic} messages"


def checked_paths(data: dict, diagnostics: bool) -> list[tuple[str, str]]:
    """(panel kind, path) of the layout's paths, with or without the /diagnostics ones."""
    by_output = {s["output"]: s for s in scripts(data).values()}
    items = [(panel.partition("!")[0], path) for panel, path in panel_paths(data)]
    items += [("script", path) for name in SCRIPT_READS for path in SCRIPT_READS[name]]
    items += [("script", topic) for s in scripts(data).values() for topic in s["inputs"]]

    def on_diagnostics(path: str) -> bool:
        topic = split_path(path)[0]
        if topic in by_output:
            return DIAGNOSTICS in by_output[topic]["inputs"]
        return topic == DIAGNOSTICS

    return [(kind, path) for kind, path in items if on_diagnostics(path) == diagnostics]


# ---------------------------------------------------------------- tests
def test_every_placed_panel_has_a_config_and_every_config_is_placed():
    data = layout()
    placed = all_placed(data)
    assert len(placed) == len(set(placed)), "a panel is placed twice"
    assert sorted(placed) == sorted(data["configById"]), "placed panels vs configById"
    assert set(data) >= {"configById", "layout", "userNodes", "globalVariables"}


def test_user_scripts_name_what_they_read_and_write_studio_script_topics():
    for name, script in scripts(layout()).items():
        assert script["output"].startswith("/studio_script/"), script["output"]
        assert "export default function script(" in script["source"]
        for path in SCRIPT_READS[name]:
            topic, tokens = split_path(path)
            assert topic in script["inputs"], f"{name} reads {topic} without it as an input"
            names = [t["name"] or t["literal"] for t in tokens if t["name"] or t["literal"]]
            for word in names:
                assert word.strip("\"'") in script["source"], f"{name} does not read {word}"


def test_the_layout_names_the_modules_1_to_8_and_what_the_issue_asks_for():
    text = LAYOUT.read_text()
    for index in range(8):
        assert f"/module_states.thrust[{index}]" in text
        assert f"/module_states.available_max_thrust[{index}]" in text
        assert f"/module_states.health[{index}]" in text
    for needle in ("/reference.points[0]", "/structure_markers", "governor_scale", '"phase"'):
        assert needle in text, needle


@pytest.mark.timeout(300)
def test_every_path_of_the_layout_resolves_in_a_run_flight_bag(flight_bag):
    data = layout()
    outputs = {s["output"]: {**s, "name": name} for name, s in scripts(data).items()}
    problems = [
        reason
        for kind, path in checked_paths(data, diagnostics=False)
        if (reason := unresolved(path, flight_bag, kind, outputs))
    ]
    assert problems == []


@pytest.mark.timeout(300)
def test_the_diagnostics_paths_resolve_once_the_controller_publishes_them(flight_bag):
    if DIAGNOSTICS not in flight_bag:
        pytest.skip(
            "the bag has no /diagnostics yet (the controller's flight phases, governor and "
            "DiagnosticArray of issue 15): its paths are checked once it is recorded"
        )
    data = layout()
    outputs = {s["output"]: {**s, "name": name} for name, s in scripts(data).items()}
    problems = [
        reason
        for kind, path in checked_paths(data, diagnostics=True)
        if (reason := unresolved(path, flight_bag, kind, outputs))
    ]
    assert problems == []


def test_the_checker_finds_what_a_bag_does_not_have(flight_bag):
    outputs = {s["output"]: {**s, "name": n} for n, s in scripts(layout()).items()}
    for kind, path, reason in [
        ("Plot", "/module_states.thrust[30]", "resolves to nothing"),
        ("Plot", "/odom.pose.pose.position.w", "no field"),
        ("Plot", "/no_such_topic.x", "no /no_such_topic"),
        ("Plot", "/module_states.structure_id", "not a number"),
        ("Plot", "/studio_script/modquad_thrust_use.smallest", "outputs no field"),
        ("StateTransitions", "/odom.pose.pose", "neither a number nor a string"),
    ]:
        assert reason in (unresolved(path, flight_bag, kind, outputs) or ""), path


def test_the_diagnostics_paths_resolve_on_an_array_with_the_keys_of_issue_15():
    """The keys the layout reads -- phase, allocation_status, governor_scale -- as issue 15 names
    them, on a DiagnosticArray built here (the real one is checked in a bag above).
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {name.rpartition("/")[2]: store.types[name] for name in store.types}
    stamp = types["Time"](sec=1, nanosec=0)
    values = [
        types["KeyValue"](key=key, value=value)
        for key, value in (
            ("phase", "flight"),
            ("allocation_status", "ok"),
            ("governor_scale", "0.750"),
            ("governor_min_scale", "0.600"),
        )
    ]
    status = types["DiagnosticStatus"](
        level=0, name="controller_node: flight", message="flight", hardware_id="", values=values
    )
    array = types["DiagnosticArray"](
        header=types["Header"](stamp=stamp, frame_id=""), status=[status]
    )
    data = layout()
    outputs = {s["output"]: {**s, "name": n} for n, s in scripts(data).items()}
    paths = checked_paths(data, diagnostics=True)
    assert len(paths) >= 4  # phase, allocation status, the script's input and what it reads
    problems = [
        reason
        for kind, path in paths
        if (reason := unresolved(path, {DIAGNOSTICS: [array]}, kind, outputs))
    ]
    assert problems == []
