"""The docs in docs/ say what the code does: fields and defaults, CLI options, report keys."""

from __future__ import annotations

import re
import types
import typing
from pathlib import Path

import pytest
import yaml
from pydantic import BaseModel

from grasp_planner.cli.command import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_FAILS,
    EXIT_HOLDS,
    build_parser,
)
from grasp_planner.io import object_schema as _schema
from grasp_planner.io.object_file import Scene, schema_defaults

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def table_rows(text: str) -> dict[str, list[str]]:
    """Rows of the markdown tables whose first cell is a `code` name: name → cells."""
    rows = {}
    for line in text.splitlines():
        match = re.match(r"\|\s*`([^`]+)`", line)
        if match:
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            rows[match.group(1)] = cells
    return rows


def _models(annotation) -> list[type[BaseModel]]:
    """The schema models inside an annotation (through Optional, unions and Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, _schema._Strict):
        return [annotation]
    origin = typing.get_origin(annotation)
    if origin is list:
        return []
    if origin is typing.Annotated:
        return _models(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        return [m for arg in typing.get_args(annotation) for m in _models(arg)]
    return []


def schema_fields() -> dict[str, list]:
    """Every field path of the object file → the FieldInfo of each model that has it."""
    out: dict[str, list] = {}

    def walk(model: type[BaseModel], prefix: str) -> None:
        for name, info in model.model_fields.items():
            path, annotation = prefix + name, info.annotation
            out.setdefault(path, []).append(info)
            if typing.get_origin(annotation) is list:
                (item,) = typing.get_args(annotation)
                if isinstance(item, type) and issubclass(item, _schema._Strict):
                    walk(item, path + "[].")
                continue
            for sub in _models(annotation):
                walk(sub, path + ".")

    walk(_schema.SceneSpec, "")
    return out


CONTAINERS = {"object", "object.pose", "limits", "stiffness", "stiffness.pad", "disturbances",
              "contacts"}


def test_object_file_reference_lists_every_field_and_no_other():
    documented = set(table_rows((DOCS / "object-file.md").read_text()))
    fields = set(schema_fields()) - CONTAINERS
    assert fields - documented == set(), "fields missing from docs/object-file.md"
    assert documented - fields == set(), "docs/object-file.md lists fields the schema lacks"


def _first_value(cell: str):
    match = re.search(r"`([^`]*)`", cell)
    assert match, cell
    return yaml.safe_load(match.group(1))


def test_object_file_reference_defaults_are_the_schema_defaults():
    rows = table_rows((DOCS / "object-file.md").read_text())
    patch_defaults = {kind: schema_defaults()[f"contacts[].patch ({kind})"]
                      for kind in ("soft", "very_soft")}
    checked = 0
    for path, infos in schema_fields().items():
        if path in CONTAINERS:
            continue
        cell = rows[path][2]
        if path.startswith("contacts[].patch."):
            name = path.rsplit(".", 1)[1]
            given = {kind: yaml.safe_load(value)
                     for value, kind in re.findall(r"`([^`]*)` \((\w+)\)", cell)}
            expected = {kind: d[name] for kind, d in patch_defaults.items() if name in d}
            assert given == expected, (path, cell)
        elif all(info.is_required() for info in infos):
            assert cell.startswith("required"), (path, cell)
        elif any(info.is_required() for info in infos) and cell.startswith("required"):
            pass  # required in one friction law, absent from the others
        else:
            defaults = []
            for info in infos:
                if not info.is_required():
                    d = info.get_default(call_default_factory=True)
                    defaults.append(d.model_dump(exclude={"law"}) if isinstance(d, BaseModel)
                                    else d)
            if defaults == [None]:
                assert cell.startswith("none"), (path, cell)
            else:
                assert _first_value(cell) in defaults, (path, cell, defaults)
        checked += 1
    assert checked >= 35


def test_object_file_example_validates():
    text = (DOCS / "object-file.md").read_text()
    block = re.search(r"```yaml\n(.*?)```", text, re.S)
    assert block is not None
    scene = Scene.from_dict(yaml.safe_load(block.group(1)), source="docs/object-file.md")
    assert scene.robot == "allegro_right_hand" and len(scene.contacts) == 1
    assert scene.joint_stiffness == {"joint_12.0": 4.0}


def test_cli_page_lists_every_option_and_the_exit_codes():
    text = (DOCS / "cli.md").read_text()
    rows = table_rows(text)
    options = {s for action in build_parser()._actions for s in action.option_strings
               if s.startswith("--") and s != "--help"}
    documented = {name.split()[0].rstrip(",") for name in rows if name.startswith("--")}
    documented |= {part.strip("` ").split()[0] for name, cells in rows.items()
                   for part in cells[0].split(",") if part.strip("` ").startswith("--")}
    assert options - documented == set()
    codes = {int(m) for m in re.findall(r"^\| (\d) \|", text, re.M)}
    assert codes == {EXIT_HOLDS, EXIT_FAILS, EXIT_BAD_INPUT, EXIT_FAILED}


@pytest.fixture(scope="module")
def report():
    from grasp_planner import plan

    return plan(None, ROOT / "robots" / "tri_hand_sphere.yaml", samples=200).to_dict()


def test_report_page_documents_every_key(report):
    text = (DOCS / "report.md").read_text()
    keys = set(re.findall(r"`([A-Za-z_0-9]+)`", text))
    frames = {c["frame"] for c in report["contacts"]} | set(report["joint_torques"])
    missing = set()

    def walk(value, depth=0):
        if isinstance(value, dict):
            for k, v in value.items():
                if k not in frames and k not in keys:
                    missing.add(k)
                walk(v, depth + 1)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            walk(value[0], depth + 1)

    walk(report)
    assert report["disturbances"] and report["stiffness"]  # the sections were there to read
    assert missing == set()


def test_no_file_points_outside_the_repository():
    name = "DESIGN" + ".md"
    suffixes = {".py", ".md", ".yaml", ".yml", ".toml", ".txt", ".cfg", ".urdf"}
    # the project's own folders only: a CI virtual environment may sit in the checkout
    files = [p for folder in ("grasp_planner", "tests", "docs", "benchmarks", "examples",
                              "robots", ".ci")
             for p in (ROOT / folder).rglob("*") if p.is_file()
             and (p.suffix in suffixes or p.parent.name == ".ci")]
    files += [p for p in ROOT.iterdir() if p.is_file() and p.suffix in suffixes]
    assert len(files) > 50
    offenders = [str(p.relative_to(ROOT)) for p in files
                 if name in p.read_text(encoding="utf-8", errors="replace")]
    assert offenders == []


def test_readme_links_the_contract_pages():
    readme = (ROOT / "README.md").read_text()
    for page in ("conventions.md", "object-file.md", "cli.md", "report.md"):
        assert f"(docs/{page})" in readme and (DOCS / page).is_file()


def _batch_section() -> str:
    text = (DOCS / "search-and-batch.md").read_text()
    return text[text.index("## Batch"):text.index("### Find a grasp")]


def test_batch_page_lists_every_manifest_field_and_where_it_may_be():
    """The manifest table: exactly the fields of a job; "defaults" exactly where the
    defaults mapping takes them; the defaults column says "required" for required ones."""
    from grasp_planner.batch.manifest import JobSpec, ManifestSpec

    rows = {name: cells for name, cells in table_rows(_batch_section()).items()
            if not name.startswith("-") and name != "MANIFEST"}
    assert set(rows) == set(JobSpec.model_fields)
    defaults_model = ManifestSpec.model_fields["defaults"].annotation
    in_defaults = {name for name, cells in rows.items() if "defaults" in cells[1]}
    assert in_defaults == set(defaults_model.model_fields)
    for name, info in JobSpec.model_fields.items():
        assert rows[name][2].startswith("required") == info.is_required(), name


def test_batch_page_and_help_list_every_batch_option():
    from grasp_planner.batch.manifest import JobSpec
    from grasp_planner.cli.batch import build_parser as batch_parser

    rows = table_rows(_batch_section())
    options = {s for action in batch_parser()._actions for s in action.option_strings
               if s.startswith("--") and s != "--help"}
    documented = {part.strip("` ").split()[0] for cells in rows.values()
                  for part in cells[0].split(",") if part.strip("` ").startswith("--")}
    assert options == documented
    main_help = build_parser().format_help()
    assert "plan-grasp batch MANIFEST --out RESULTS.parquet" in " ".join(main_help.split())
    batch_help = " ".join(batch_parser().format_help().split())
    for field in JobSpec.model_fields:  # the epilog names every manifest field
        assert re.search(rf"\b{field}\b", batch_help), field


def test_every_repository_path_named_in_the_text_exists():
    """A path into tests/, docs/ or the package named in any text file of the repository
    (docs, docstrings, comments, object files) exists: a file moved (the layout step moved
    every module and test) leaves no stale name behind."""
    import re
    import subprocess

    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    if not files:
        pytest.skip("not a git checkout")
    named = re.compile(r"(?<![\w/.-])((?:tests|docs|grasp_planner)/[\w./-]*\w)")
    stale = []
    for name in files:
        if not name.endswith((".py", ".md", ".yaml", ".toml")) or name.startswith("tests/data/"):
            continue
        for match in named.finditer((ROOT / name).read_text(encoding="utf-8", errors="ignore")):
            path = match.group(1)
            # the installed examples are robots/ under another name (pyproject's package-dir)
            if not path.startswith("grasp_planner/examples") and not (ROOT / path).exists():
                stale.append(f"{name}: {path}")
    assert not stale, stale
