"""Every report the CLI writes fits the shipped JSON Schema; docs/report.md lists its keys."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from grasp_planner.cli import command as cli
from grasp_planner.io.catalog import bundled_examples
from grasp_planner.report.document import ContactReport, Report
from grasp_planner.report.schema import schema, schema_keys, validate

jsonschema = pytest.importorskip("jsonschema")
ROOT = Path(__file__).resolve().parents[2]


def _cli_report(tmp_path, *args) -> dict:
    out = tmp_path / "report.json"
    code = cli.main([*map(str, args), "--json", str(out)])
    data = json.loads(out.read_text())
    # the exit code is the verdict's under the gate (default stable), not the status alone
    assert code == data["verdict"]["exit_code"] == (0 if data["verdict"]["passed"] else 1)
    assert data["verdict"]["passed"] <= (data["status"] == "holds")
    return data


def test_the_schema_is_a_valid_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(schema())


@pytest.mark.parametrize("name", sorted(bundled_examples()))
def test_every_bundled_example_report_validates(tmp_path, name):
    data = _cli_report(tmp_path, name, "--samples", "300")
    validate(data)
    assert data["disturbances"]["samples"] == 300 and "stiffness" in data


@pytest.mark.parametrize("args", [
    ("--objective", "max_margin", "--no-disturbances"),
    ("--objective", "min_force", "--no-redistribute", "--samples", "200"),
    ("--objective", "robust", "--samples", "200", "--no-redistribute"),
    ("--model", "exact", "--no-disturbances"),
    ("--model", "box", "--no-disturbances"),
])
def test_objectives_and_models_validate(tmp_path, args):
    validate(_cli_report(tmp_path, "allegro_sphere", *args))


def test_infeasible_report_validates_and_the_schema_rejects_wrong_reports(tmp_path):
    import yaml

    path = bundled_examples()["tri_hand_sphere"]
    data = yaml.safe_load(path.read_text())
    data["object"]["mass"] = 50.0
    data["robot"] = str(path.with_name(data["robot"]))
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(yaml.safe_dump(data))
    report = _cli_report(tmp_path, heavy)
    assert report["status"] == "infeasible"
    validate(report)
    no_model = {k: v for k, v in report.items() if k != "model"}
    for broken in ({**report, "status": "wobbly"}, no_model,
                   {**report, "contacts": [{**report["contacts"][0], "force": [1.0]}]}):
        with pytest.raises(jsonschema.ValidationError):
            validate(broken)


def _nodes(s: dict) -> dict:
    """The schema node of each report type (dataclass) of grasp_planner.report.sections/report."""
    from grasp_planner.report import sections

    props = s["properties"]
    dist, stiff, stab = props["disturbances"], props["stiffness"], props["stability"]
    return {Report: s, ContactReport: s["$defs"]["contact"],
            sections.SolverSection: props["solver"], sections.DisturbanceSection: dist,
            sections.WorstSample: dist["properties"]["worst_sample"],
            sections.WorstPush: dist["properties"]["worst_directions"]["additionalProperties"],
            sections.StiffnessSection: stiff, sections.StiffnessSide: s["$defs"]["side"],
            sections.GraspStiffnessChange: stiff["properties"]["grasp_stiffness"],
            sections.PadSection: s["$defs"]["contact"]["properties"]["pad_stiffness"],
            sections.SimulationSection: props["simulation"],
            sections.SimulationHold: props["simulation"]["properties"]["hold"],
            sections.StabilitySection: stab,
            sections.StabilityDriver: stab["properties"]["drivers"]["items"],
            sections.StabilityContact: stab["properties"]["contacts"]["additionalProperties"],
            sections.LevelSection: s["$defs"]["level"], sections.VerdictSection: props["verdict"],
            sections.GripperSection: props["gripper"]}


def test_the_schema_has_exactly_the_fields_of_the_report_types():
    """Keys = dataclass fields; required = fields without a default. A new field of a report
    type must be added to grasp_planner/report/report.schema.json (and docs/report.md updated)."""
    for cls, node in _nodes(schema()).items():
        fields = dataclasses.fields(cls)
        assert set(node["properties"]) == {f.name for f in fields}, cls.__name__
        no_default = {f.name for f in fields if f.default is dataclasses.MISSING
                      and f.default_factory is dataclasses.MISSING}
        assert set(node.get("required", ())) == no_default, cls.__name__


def test_the_report_page_documents_exactly_the_schema_keys():
    """docs/report.md: every schema key appears, and its tables' key column names no other."""
    import re

    text = (ROOT / "docs" / "report.md").read_text()
    documented = set(re.findall(r"`([A-Za-z_0-9]+)`", text))
    assert schema_keys() - documented == set(), "keys of the schema missing from docs/report.md"
    first_column = {k for line in re.findall(r"^\| ([^|]*) \|", text, re.M)
                    for k in re.findall(r"`([A-Za-z_0-9]+)`", line)}
    assert first_column - schema_keys() == set(), "docs/report.md lists keys the schema lacks"


def test_pad_stiffness_is_a_typed_section_with_the_documented_keys():
    """contacts[i].pad_stiffness is a PadSection (read by attribute); JSON keys unchanged."""
    import grasp_planner as gp
    from grasp_planner.report import sections
    from grasp_planner.viz import tables

    report = gp.plan(None, ROOT / "robots" / "tri_hand_sphere.yaml", disturbances=False)
    pads = [c.pad_stiffness for c in report.contacts]
    assert pads and all(isinstance(p, sections.PadSection) for p in pads)
    data = report.to_dict()["contacts"][0]["pad_stiffness"]
    assert list(data) == ["normal", "tangential", "torsional", "source"]
    assert data["normal"] == pads[0].normal > 0
    assert tables.pad_table(report) is not None


def test_the_report_says_its_version_and_the_configuration_it_planned(tmp_path):
    """``version`` is the package's; ``configuration`` set in an object file gives the same q."""
    import yaml

    import grasp_planner as gp
    from grasp_planner.version import __version__

    data = yaml.safe_load((ROOT / "robots" / "allegro_sphere.yaml").read_text())
    scene = gp.load_scene(data)
    report = gp.plan(None, scene, disturbances=False).to_dict()
    validate(report)
    assert report["version"] == __version__
    hand = gp.load_hand("allegro_right_hand")
    assert set(report["configuration"]) == set(hand.joint_names)
    assert report["configuration"] == pytest.approx(data["configuration"], abs=0)
    again = gp.load_scene({**data, "configuration": report["configuration"]})
    np.testing.assert_array_equal(gp.build_grasp(hand, again).q,
                                  gp.build_grasp(hand, scene).q)


def test_named_configuration_inverts_configuration_for_unbounded_joints(tmp_path):
    """A continuous joint (cos, sin in q) comes back as its angle."""
    import grasp_planner as gp

    urdf = (ROOT / "robots" / "tri_hand.urdf").read_text().replace(
        'type="revolute"', 'type="continuous"', 1)
    path = tmp_path / "tri_hand_continuous.urdf"
    path.write_text(urdf)
    hand = gp.load_hand(path, cache=False)
    assert hand.nq == hand.nv + 1
    neutral = hand.named_configuration(hand.neutral())
    angles = {name: value + 0.01 * (k + 1) for k, (name, value) in enumerate(neutral.items())}
    angles[hand.joint_names[0]] = 2.5  # the continuous joint: beyond any revolute limit
    q = hand.configuration(angles)
    named = hand.named_configuration(q)
    assert named == pytest.approx(angles, abs=1e-12)
    np.testing.assert_allclose(hand.configuration(named), q, atol=1e-12)
