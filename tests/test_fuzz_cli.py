"""A hostile pass over ``plan-grasp``: malformed and adversarial inputs, each run in its
own process under a memory limit, asserting the contract for every one of them:

- the exit code is a documented one (0 holds, 1 slips/infeasible, 2 bad input, 3 failed),
  and 3 only as ``status: failed``, never as an internal error;
- exit 2 prints exactly one line on standard error (``plan-grasp: error: ...``);
- no traceback, ever;
- no file changes but the named outputs;
- every case ends within :data:`TIMEOUT` seconds under an address-space limit of
  :data:`MEMORY_LIMIT` bytes (``resource.setrlimit(RLIMIT_AS)`` in the child).

The corpus is generated: fixed cases for each class of failure found before (devices,
FIFOs, folders, alias bombs, huge values and counts, output paths that are inputs — the
object file, the URDF, the object's mesh or a link to one, in plain and search mode —,
outputs on standard output, bad URDFs, solver-breaking coefficients, bad options, search
options) plus seeded random mutations of the
tri_hand object file (values swapped for hostile ones, keys deleted or invented,
contacts duplicated).

The second round's corpus (:func:`surfaces_corpus`) covers what came after: the grasp
search (outputs against the URDF and the mesh, every option, bounded counts), mesh
objects (devices, junk, caps, scales, seams), ``plan-grasp batch`` (outputs against every
job's files, bad jobs, the results folder, schedulers) and the Python API (bad arguments
at every entry point must raise the package's one-line errors). Run it alone for the
corpus statistics::

    python tests/test_fuzz_cli.py --random 200
    python tests/test_fuzz_cli.py --only-surfaces --surfaces 60
"""

from __future__ import annotations

import argparse
import collections
import copy
import hashlib
import json
import os
import resource
import shutil
import stat
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TRI = ROOT / "robots" / "tri_hand_sphere.yaml"
URDF = ROOT / "robots" / "tri_hand.urdf"
MEMORY_LIMIT = 2 * 2**30  # the CLI maps about 0.5 GiB of address space on a normal run
TIMEOUT = 60.0
DOCUMENTED = {0, 1, 2, 3}

HOSTILE_VALUES = [None, "", "nan", float("nan"), float("inf"), -1, 0, -0.0, 1e308, -1e308,
                  1e-320, True, [], {}, "x" * 5000, [1.0] * 500, {"a": {"b": [1, 2]}},
                  "\x1b[31mred\x07", 2**70, "auto", "urdf", [0.0, 0.0, 0.0], [1, "a", None]]


@dataclass
class Case:
    """One run: its arguments (relative to its folder), the exit codes allowed, outputs."""

    name: str
    args: list[str]
    allowed: set[int] = field(default_factory=lambda: set(DOCUMENTED))
    outputs: tuple[str, ...] = ()  # files (or folders, with everything in them) it may write
    setup: object = None  # callable(folder) creating extra files
    stdout_kind: str | None = None  # json/yaml/html/xml: with exit 0 or 1, stdout is only that
    seconds: float | None = None  # a tighter bound than TIMEOUT (fail-fast cases)
    api: str | None = None  # a Python call run in a child instead of the command line
    says: str = ""  # words the error line must hold


@dataclass
class Outcome:
    case: Case
    code: int
    stdout: str
    stderr: str
    seconds: float
    max_rss: int  # bytes
    changed: list[str]
    leftover: bool = False  # a process of the case's group outlived it

    def problems(self) -> list[str]:
        out = []
        if self.code not in self.case.allowed:
            out.append(f"exit {self.code} not in {sorted(self.case.allowed)}")
        text = self.stdout + self.stderr
        if "Traceback" in text:
            out.append("traceback")
        if "internal error" in self.stderr:
            out.append("internal error")
        if self.case.api is not None:
            return out + self._api_problems()
        batch = self.case.args[:1] == ["batch"]
        if self.code == 2:
            lines = self.stderr.strip().splitlines()
            prefix = "plan-grasp batch: error: " if batch else "plan-grasp: error: "
            if len(lines) != 1 or not lines[0].startswith(prefix):
                out.append(f"{len(lines)} stderr lines: {self.stderr[:300]!r}")
            elif self.case.says not in lines[0]:
                out.append(f"the error does not say {self.case.says!r}")
        if self.code == 3 and not batch and "status: failed" not in self.stdout:
            out.append("exit 3 without status: failed")
        # exit 1 may write nothing ("no candidate holds; nothing written")
        if self.case.stdout_kind and (self.code == 0 or self.code == 1 and self.stdout):
            why = _not_only(self.case.stdout_kind, self.stdout)
            if why:
                out.append(f"stdout is not only {self.case.stdout_kind}: {why}")
        if self.changed:
            out.append(f"changed {self.changed}")
        if self.leftover:
            out.append("left a process running")
        bound = self.case.seconds or TIMEOUT
        if self.seconds > bound:
            out.append(f"took {self.seconds:.0f} s (bound {bound:g} s)")
        return out

    def _api_problems(self) -> list[str]:
        """An API case prints one line: ``package-error TYPE: message`` or ``returned``."""
        lines = self.stdout.strip().splitlines()
        if self.code != 0 or len(lines) != 1:
            return [f"exit {self.code}, {len(lines)} stdout lines: {self.stdout[:300]!r}"]
        if not lines[0].startswith(("package-error ", "returned")):
            return [f"not a package error: {lines[0][:300]}"]
        if self.changed:
            return [f"changed {self.changed}"]
        return []


def _not_only(kind: str, text: str) -> str:
    """Why ``text`` is not one document of ``kind`` ('' when it is)."""
    try:
        if kind == "json":
            json.loads(text)
        elif kind == "yaml":
            if not isinstance(yaml.safe_load(text), dict):
                return "not a mapping"
        elif kind == "html":
            if not text.lstrip().lower().startswith(("<!doctype html", "<html")):
                return repr(text[:80])
        elif kind == "xml":
            import xml.etree.ElementTree as ElementTree

            ElementTree.fromstring(text)
    except Exception as exc:  # noqa: BLE001 - any parse failure is the finding
        return f"{type(exc).__name__}: {str(exc)[:120]}"
    return ""


def _base() -> dict:
    data = yaml.safe_load(TRI.read_text())
    data["robot"] = "tri_hand.urdf"
    return data


def _dump(data) -> str:
    return yaml.safe_dump(data, allow_unicode=False, sort_keys=False)


def _writer(name: str, text: str | bytes):
    def setup(folder: Path) -> None:
        path = folder / name
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
    return setup


def _setups(*fns):
    def setup(folder: Path) -> None:
        for fn in fns:
            fn(folder)
    return setup


def _sparse_stl(name: str, faces: int):
    """A binary STL header for ``faces`` triangles and a hole of 50 bytes each (no disk)."""
    def setup(folder: Path) -> None:
        with open(folder / name, "wb") as f:
            f.write(bytes(80) + faces.to_bytes(4, "little"))
            f.truncate(84 + 50 * faces)
    return setup


def _bomb(levels: int) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _split_ball(name: str):
    """Write the tri_hand's 30 mm ball as an icosphere OBJ whose every triangle has its own
    vertices and texture coordinates (open until merged by position)."""
    def setup(folder: Path) -> None:
        import trimesh
        from test_mesh_hardening import split_obj

        ball = trimesh.creation.icosphere(3, _base()["object"]["shape"]["sphere"]["radius"])
        (folder / name).write_text(split_obj(ball, normals=False))
    return setup


def fixed_cases() -> list[Case]:
    """One or more cases per class of failure of the hardening issue."""
    base = _base()
    good = _dump(base)

    def variant(edit) -> str:
        data = copy.deepcopy(base)
        edit(data)
        return _dump(data)

    def mesh(path: str, **params):  # the tri_hand file with a mesh for its ball
        return _writer("mesh.yaml", variant(lambda d: d["object"].update(
            shape={"mesh": {"path": path, **params}})))

    def dup(d):
        d["contacts"].append(dict(d["contacts"][0]))

    many = variant(lambda d: d.update(contacts=[dict(d["contacts"][0], offset=[i * 1e-4, 0, 0],
                                                     distinct_patch=True) for i in range(5000)]))
    bare = '<robot name="x"><link name="a"/></robot>'
    bad_joint = ('<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent '
                 'link="a"/><child link="b"/></joint></robot>')
    bad, err = {2}, "obj.yaml"
    cases = [
        Case("good", [err, "--no-disturbances", "--json", "out.json"], {0}, ("out.json",)),
        Case("dev-zero", ["/dev/zero"], bad),
        Case("dev-null", ["/dev/null"], bad),
        Case("fifo", ["fifo.yaml"], bad, setup=lambda f: os.mkfifo(f / "fifo.yaml")),
        Case("folder-object", ["."], bad),
        Case("folder-robot", ["sub", err], bad, setup=lambda f: (f / "sub").mkdir()),
        Case("empty", ["empty.yaml"], bad, setup=_writer("empty.yaml", "")),
        Case("comment-only", ["c.yaml"], bad, setup=_writer("c.yaml", "# nothing\n")),
        Case("alias-bomb-1e9", ["bomb.yaml"], bad, setup=_writer("bomb.yaml", _bomb(9))),
        Case("alias-recursive", ["rec.yaml"], bad, setup=_writer("rec.yaml", "&a [*a]\n")),
        Case("deep-nesting", ["deep.yaml"], bad,
             setup=_writer("deep.yaml", "a: " + "[" * 3000 + "]" * 3000 + "\n")),
        Case("huge-normal", ["big.yaml"], bad, setup=_writer("big.yaml", variant(
            lambda d: d["contacts"][0].update(normal="HUGE")).replace("HUGE", "[" + "9" * 10**6
                                                                      + ", 1, 2]"))),
        Case("huge-integer", ["int.yaml"], bad, setup=_writer("int.yaml", variant(
            lambda d: d["object"].update(mass="HUGE")).replace("HUGE", "9" * 5000))),
        Case("overflow-integer", ["int.yaml"], bad, setup=_writer("int.yaml", variant(
            lambda d: d["contacts"][0].update(normal=[10**400, 1, 0])))),
        Case("overflow-float", ["flt.yaml", "--no-disturbances"], bad | {0, 1}, setup=_writer(
            "flt.yaml", variant(lambda d: d["contacts"][0].update(normal=[1e308, 1e308, 0])))),
        Case("oversized", ["huge.yaml"], bad,
             setup=_writer("huge.yaml", good + "#" * (5 * 2**20) + "\n")),
        Case("binary", ["bin.yaml"], bad, setup=_writer("bin.yaml", b"\xff\xfe\x00\x01" * 64)),
        Case("5000-contacts", ["many.yaml"], bad, setup=_writer("many.yaml", many)),
        Case("duplicate-frame", ["dup.yaml"], bad, setup=_writer("dup.yaml", variant(dup))),
        Case("control-chars", ["ctl.yaml"], bad, setup=_writer("ctl.yaml", variant(
            lambda d: d["contacts"][0].update(frame="f1\x1b[2J\x07tip")))),
        Case("min-normal-zero", ["fmin.yaml"], bad, setup=_writer("fmin.yaml", variant(
            lambda d: d.update(limits={"min_normal_force": 0})))),
        Case("mu-1e12", ["mu.yaml", "--no-disturbances"], {0, 3}, setup=_writer(
            "mu.yaml", good.replace("mu: 0.7", "mu: 1.0e+12"))),
        Case("mu-tiny", ["mu.yaml", "--no-disturbances"], {0, 1}, setup=_writer(
            "mu.yaml", good.replace("mu: 0.7", "mu: 1.0e-06"))),
        Case("too-heavy", ["heavy.yaml", "--no-disturbances"], {1}, setup=_writer(
            "heavy.yaml", variant(lambda d: d["object"].update(mass=50.0)))),
        Case("urdf-no-joints", ["bare.urdf", err], bad, setup=_writer("bare.urdf", bare)),
        Case("urdf-bad-joint", ["bad.urdf", err], bad, setup=_writer("bad.urdf", bad_joint)),
        Case("seed-negative", [err, "--seed", "-1"], bad),
        Case("samples-huge", [err, "--samples", str(10**12)], bad),
        Case("samples-float", [err, "--samples", "1e8"], bad),
        Case("alpha-target-inf", [err, "--objective", "min_force", "--alpha-target", "inf"], bad),
        Case("unknown-option", [err, "--bogus"], bad),
        Case("json-is-input", [err, "--json", err], bad),
        Case("json-is-urdf", [err, "--json", "tri_hand.urdf"], bad),
        Case("json-equals-plot", [err, "--json", "x.png", "--plot", "x.png"], bad),
        Case("json-folder-slash", [err, "--json", "sub/"], bad,
             setup=lambda f: (f / "sub").mkdir()),
        Case("json-new-folder-slash", [err, "--json", "newdir/"], bad),
        Case("json-empty", [err, "--json", ""], bad),
        # a link to the device, never the device itself: a renaming writer would replace the
        # system's /dev/null (the link's replacement is caught as a changed file instead)
        Case("json-link-to-dev-null", [err, "--no-disturbances", "--json", "null"], {0},
             setup=lambda f: (f / "null").symlink_to(os.devnull)),
        Case("huge-quaternion", ["q.yaml", "--no-disturbances"], {0}, setup=_writer(
            "q.yaml", variant(lambda d: d["object"].update(pose={
                "position": d["object"]["pose"]["position"], "quaternion": [0, 0, 0, 1e200]})))),
        Case("mesh-dev-zero", ["mesh.yaml"], bad, setup=mesh("/dev/zero"),
             says="/dev/zero: not a regular file"),
        Case("mesh-fifo", ["mesh.yaml"], bad, says="m.stl: not a regular file",
             setup=_setups(mesh("m.stl"), lambda f: os.mkfifo(f / "m.stl"))),
        Case("mesh-folder", ["mesh.yaml"], bad, says="m.stl: is a folder",
             setup=_setups(mesh("m.stl"), lambda f: (f / "m.stl").mkdir())),
        Case("mesh-junk-stl", ["mesh.yaml"], bad, says="m.stl: not a readable STL file",
             setup=_setups(mesh("m.stl"),
                           _writer("m.stl", np.random.default_rng(0).bytes(5000)))),
        Case("mesh-stl-header-1e8-faces", ["mesh.yaml"], bad, says="not a readable STL file",
             setup=_setups(mesh("m.stl"),
                           _writer("m.stl", bytes(80) + (10**8).to_bytes(4, "little")))),
        Case("mesh-stl-600k-faces-sparse", ["mesh.yaml"], bad, says="600000 faces (at most",
             setup=_setups(mesh("m.stl"), _sparse_stl("m.stl", 600_000))),
        Case("mesh-huge-scale", ["mesh.yaml"], bad, says="mesh.scale:",
             setup=_setups(mesh("ball.obj", scale=1e300), _split_ball("ball.obj"))),
        Case("mesh-split-obj-loads", ["mesh.yaml", "--no-disturbances"], {0},
             setup=_setups(mesh("ball.obj"), _split_ball("ball.obj"))),
    ]
    # every file a run reads is an input, in both modes; '-' outputs; search-mode options
    mesh, fast = _setups(_ball_mesh, _writer("mesh.yaml", variant(
        lambda d: d["object"].update(shape={"mesh": {"path": "ball.stl"}})))), \
        ["--search", "2", "--workers", "1", "--samples", "20"]
    cases += [
        Case("search-json-is-urdf", [err, "--search", "3", "--json", "tri_hand.urdf"], bad),
        Case("search-write-best-is-urdf", [err, *fast, "--write-best", "tri_hand.urdf"], bad),
        Case("search-json-is-mesh", ["mesh.yaml", *fast, "--json", "ball.stl"], bad,
             setup=mesh),
        Case("json-is-mesh", ["mesh.yaml", "--json", "ball.stl"], bad, setup=mesh),
        Case("html-is-mesh-link", ["mesh.yaml", "--html", "view.html"], bad, setup=_setups(
            mesh, lambda f: (f / "view.html").symlink_to("ball.stl"))),
        Case("export-mujoco-mesh", ["mesh.yaml", "--export-mujoco", "scene.xml"], bad,
             setup=mesh),
        Case("plot-dash", [err, "--plot", "-"], bad),
        Case("two-dashes", [err, *fast, "--json", "-", "--write-best", "-"], bad),
        Case("export-mujoco-dash", [err, "--no-disturbances", "--export-mujoco", "-"], {0}),
        Case("write-best-dash", [err, *fast, "--write-best", "-"], {0, 1}),
        Case("search-plot-best", [err, *fast, "--objective", "max_margin", "--no-disturbances",
                                  "--plot", "best.png"], {0, 1}, ("best.png",)),
        Case("search-seed-negative", [err, "--search", "3", "--seed", "-1"], bad),
        Case("search-safety-inf", [err, "--search", "3", "--safety", "inf"], bad),
        Case("search-alpha-target-0", [err, "--search", "3", "--objective", "min_force",
                                       "--alpha-target", "0"], bad),
        Case("write-best-without-search", [err, "--write-best", "best.yaml"], bad),
    ]
    for c in cases:
        c.setup = _setups(_writer(err, good), c.setup) if c.setup else _writer(err, good)
    return cases


def _ball_mesh(folder: Path) -> None:
    """ball.stl: the tri_hand ball (30 mm) as a triangle mesh."""
    import trimesh

    trimesh.creation.icosphere(subdivisions=2, radius=0.03).export(folder / "ball.stl")


def _leaves(data, path=()):
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _leaves(v, (*path, i))
    if path:
        yield path


def _set(data, path, value):
    for key in path[:-1]:
        data = data[key]
    data[path[-1]] = value


def _delete(data, path):
    for key in path[:-1]:
        data = data[key]
    if isinstance(data, dict):
        del data[path[-1]]
    else:
        data.pop(path[-1])


def random_cases(n: int, seed: int = 0) -> list[Case]:
    """n seeded mutations of the tri_hand object file (1–3 edits each)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        data = _base()
        edits = []
        for _ in range(int(rng.integers(1, 4))):
            paths = [p for p in _leaves(data) if p != ("robot",)]
            path = paths[int(rng.integers(len(paths)))]
            kind = rng.choice(["value", "value", "delete", "invent", "duplicate"])
            if kind == "value":
                value = HOSTILE_VALUES[int(rng.integers(len(HOSTILE_VALUES)))]
                _set(data, path, copy.deepcopy(value))
            elif kind == "delete":
                _delete(data, path)
            elif kind == "invent" and isinstance(data.get(path[0]), dict):
                data[path[0]]["zz_unknown"] = 1
            elif kind == "duplicate":
                data["contacts"].append(copy.deepcopy(data["contacts"][0]))
            edits.append(f"{kind}:{'.'.join(map(str, path))}")
        args = ["m.yaml", "--no-disturbances"] if k % 4 else ["m.yaml", "--samples", "200"]
        out.append(Case(f"random-{k} ({', '.join(edits)})", args,
                        setup=_setups(_writer("m.yaml", _dump(data)))))
    return out


# --- The second round: search, meshes, batch, outputs of every kind and the Python API ---

def _ball_mesh(name: str = "ball.stl", subdivisions: int = 3, split: bool = False):
    """A closed icosphere of the tri_hand ball's radius; ``split``: every face its own
    three vertices (as a texture-seamed OBJ export has them)."""
    def setup(folder: Path) -> None:
        import trimesh

        mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.03)
        if split:
            faces = np.arange(3 * len(mesh.faces)).reshape(-1, 3)
            mesh = trimesh.Trimesh(mesh.vertices[mesh.faces.reshape(-1)], faces, process=False)
        mesh.export(folder / name)
    return setup


def _mesh_doc(path: str = "ball.stl", scale=1.0, base: dict | None = None) -> dict:
    data = copy.deepcopy(base or _base())
    data["object"]["shape"] = {"mesh": {"path": path, "scale": scale}}
    return data


def _search_doc(base: dict | None = None) -> dict:
    """The tri_hand ball as a search file: no configuration, no pose, each finger's pad."""
    data = copy.deepcopy(base or _base())
    data["configuration"] = "auto"
    del data["object"]["pose"]
    for c in data["contacts"]:
        c.pop("normal", None)
    return data


def _stl_header(faces: int, body: int = 0) -> bytes:
    return b"\0" * 80 + faces.to_bytes(4, "little") + b"\0" * body


def _sparse(name: str, size: int):
    def setup(folder: Path) -> None:
        with open(folder / name, "wb") as handle:
            handle.truncate(size)
    return setup


def _link(name: str, target: str, hard: bool = False):
    def setup(folder: Path) -> None:
        if hard:
            os.link(folder / target, folder / name)
        else:
            (folder / name).symlink_to(target)
    return setup


SEARCH = ["--search", "2", "--workers", "1", "--samples", "20"]


def search_cases() -> list[Case]:
    """Search mode: outputs against every input, every option, bounded counts."""
    doc, mesh = _dump(_search_doc()), _dump(_search_doc(_mesh_doc()))
    bad, s = {2}, "s.yaml"
    cases = [
        Case("search-good", [s, *SEARCH, "--json", "c.json", "--write-best", "b.yaml"],
             {0, 1}, ("c.json", "b.yaml")),
        Case("search-json-is-urdf", [s, *SEARCH, "--json", "tri_hand.urdf"], bad),
        Case("search-best-is-urdf", [s, *SEARCH, "--write-best", "tri_hand.urdf"], bad),
        Case("search-best-is-object", [s, *SEARCH, "--write-best", s], bad),
        Case("search-json-is-best", [s, *SEARCH, "--json", "x", "--write-best", "x"], bad),
        Case("search-json-link-to-urdf", [s, *SEARCH, "--json", "u.json"], bad,
             setup=_link("u.json", "tri_hand.urdf")),
        Case("search-best-hardlink-to-object", [s, *SEARCH, "--write-best", "h.yaml"], bad,
             setup=_link("h.yaml", s, hard=True)),
        Case("search-json-is-mesh", ["m.yaml", *SEARCH, "--json", "ball.stl"], bad,
             setup=_setups(_writer("m.yaml", mesh), _ball_mesh())),
        Case("search-best-is-mesh", ["m.yaml", *SEARCH, "--write-best", "ball.stl"], bad,
             setup=_setups(_writer("m.yaml", mesh), _ball_mesh())),
        Case("search-mesh-good", ["m.yaml", *SEARCH, "--json", "c.json"], {0, 1}, ("c.json",),
             setup=_setups(_writer("m.yaml", mesh), _ball_mesh())),
        Case("search-json-stdout", [s, *SEARCH, "--json", "-"], {0, 1}, stdout_kind="json"),
        Case("search-best-stdout", [s, *SEARCH, "--write-best", "-"], {0, 1, 2},
             stdout_kind="yaml"),
        Case("search-two-stdout", [s, *SEARCH, "--json", "-", "--write-best", "-"], bad),
        Case("search-example-name", ["tri_hand_sphere", *SEARCH], {0, 1}),
        Case("search-zero", [s, "--search", "0"], bad),
        Case("search-negative", [s, "--search", "-3"], bad),
        Case("search-float", [s, "--search", "2.5"], bad),
        Case("search-1e20", [s, "--search", str(10**20), "--workers", "1"], bad, seconds=20),
        Case("search-1e12-2-workers", [s, "--search", str(10**12), "--workers", "2"], bad,
             seconds=20),
        Case("search-seed-negative", [s, *SEARCH, "--seed", "-1"], bad),
        Case("search-seed-2e70", [s, *SEARCH, "--seed", str(2**70)], {0, 1, 2}),
        Case("search-workers-0", [s, "--search", "2", "--workers", "0"], bad),
        Case("search-workers-40", [s, "--search", "2", "--workers", "40", "--samples", "20"],
             {0, 1}),
        Case("search-top-negative", [s, *SEARCH, "--top", "-1"], bad),
        Case("search-top-huge", [s, *SEARCH, "--top", str(10**9)], {0, 1}),
        Case("search-safety-inf", [s, *SEARCH, "--rank", "squeeze", "--safety", "inf"], bad),
        Case("search-safety-nan", [s, *SEARCH, "--rank", "squeeze", "--safety", "nan"], bad),
        Case("search-safety-half", [s, *SEARCH, "--rank", "squeeze", "--safety", "0.5"], bad),
        Case("search-alpha-target-0", [s, *SEARCH, "--alpha-target", "0"], bad),
        Case("search-samples-huge", [s, "--search", "2", "--samples", str(10**12)], bad),
        Case("search-rank-bogus", [s, *SEARCH, "--rank", "bogus"], bad),
    ]
    for option in (["--plot", "p.png"], ["--html", "p.html"], ["--export-mujoco", "p.xml"],
                   ["--simulate"], ["--objective", "max_margin"], ["--backend", "cvxpy"],
                   ["--no-disturbances"], ["--model", "ellipse"], ["--robust-set", "cross"]):
        outputs = tuple(a for a in option[1:] if "." in a)
        cases.append(Case(f"search-option{option[0]}", [s, *SEARCH, *option], {0, 1, 2},
                          outputs))
    for c in cases:
        c.setup = _setups(_writer(s, doc), c.setup) if c.setup else _writer(s, doc)
    return cases


def mesh_cases() -> list[Case]:
    """Mesh objects: hostile mesh files and values, outputs against the mesh."""
    bad, m = {2}, "m.yaml"

    def obj(path="ball.stl", scale=1.0, edit=None) -> str:
        data = _mesh_doc(path, scale)
        if edit:
            edit(data)
        return _dump(data)

    cases = [
        Case("mesh-good", [m, "--no-disturbances", "--json", "r.json"], {0, 1}, ("r.json",),
             setup=_ball_mesh()),
        Case("mesh-dev-zero", [m], bad, setup=_writer(m, obj("/dev/zero"))),
        Case("mesh-fifo", [m], bad, setup=_setups(_writer(m, obj("f.stl")),
                                                  lambda f: os.mkfifo(f / "f.stl"))),
        Case("mesh-folder", [m], bad, setup=_setups(_writer(m, obj("d.stl")),
                                                    lambda f: (f / "d.stl").mkdir())),
        Case("mesh-missing", [m], bad, setup=_writer(m, obj("none.stl"))),
        Case("mesh-empty", [m], bad, setup=_setups(_writer(m, obj("e.stl")),
                                                   _writer("e.stl", b""))),
        Case("mesh-junk-binary", [m], bad, setup=_setups(
            _writer(m, obj("j.stl")), _writer("j.stl", bytes(range(256)) * 40))),
        Case("mesh-junk-ascii", [m], bad, setup=_setups(
            _writer(m, obj("j.stl")), _writer("j.stl", "solid x\nfacet nonsense\n" * 50))),
        Case("mesh-junk-obj", [m], bad, setup=_setups(
            _writer(m, obj("j.obj")), _writer("j.obj", "v 1 2\nf 1 2 9\nv nan nan nan\n"))),
        Case("mesh-stl-claims-1e8-faces", [m], bad, setup=_setups(
            _writer(m, obj("h.stl")), _writer("h.stl", _stl_header(10**8, 500)))),
        Case("mesh-sparse-300MB", [m], bad, seconds=20, setup=_setups(
            _writer(m, obj("s.stl")), _sparse("s.stl", 300 * 2**20))),
        Case("mesh-unknown-format", [m], bad, setup=_setups(
            _writer(m, obj("ball.xyz")), _writer("ball.xyz", "1 2 3\n"))),
        Case("mesh-open", [m], bad, setup=_setups(_writer(m, obj("o.stl")), _open_mesh)),
        Case("mesh-split-vertices-obj", [m, "--no-disturbances"], {0, 1},
             setup=_setups(_writer(m, obj("seams.obj")), _ball_mesh("seams.obj", split=True))),
        Case("mesh-fine-5120-faces", [m, "--no-disturbances"], {0, 1},
             setup=_setups(_writer(m, obj("fine.stl")), _ball_mesh("fine.stl", 5))),
        Case("mesh-json-is-mesh", [m, "--json", "ball.stl"], bad, setup=_ball_mesh()),
        Case("mesh-html-is-mesh", [m, "--html", "ball.stl"], bad, setup=_ball_mesh()),
        Case("mesh-plot-is-mesh", [m, "--plot", "ball.stl"], bad, setup=_ball_mesh()),
        Case("mesh-export-is-mesh", [m, "--export-mujoco", "ball.stl"], bad,
             setup=_ball_mesh()),
        Case("mesh-json-link-to-mesh", [m, "--json", "l.json"], bad,
             setup=_setups(_ball_mesh(), _link("l.json", "ball.stl"))),
        Case("mesh-export-mujoco", [m, "--no-disturbances", "--export-mujoco", "x.xml"],
             {0, 1, 2}, ("x.xml",), setup=_ball_mesh()),
    ]
    for name, scale in (("1e300", 1e300), ("zero", 0), ("negative", -1), ("nan", "nan"),
                        ("inf", float("inf")), ("two", [1, 1]), ("zero-axis", [1, 1, 0]),
                        ("string", "x"), ("tiny", 1e-300), ("bool", True)):
        cases.append(Case(f"mesh-scale-{name}", [m], bad, setup=_writer(m, obj(scale=scale))))
    for name, quat, allowed in (("huge", [1e200, 0, 0, 1e200], {0, 1}),
                                ("tiny", [1e-200, 0, 0, 1e-200], {0, 1}),
                                ("zero", [0, 0, 0, 0], bad), ("nan", [float("nan"), 0, 0, 1], bad),
                                ("inf", [float("inf"), 0, 0, 1], bad), ("three", [0, 0, 1], bad)):
        def edit(d, quat=quat):
            d["object"]["pose"] = {"position": d["object"]["pose"]["position"],
                                   "quaternion": quat}
        cases.append(Case(f"pose-quaternion-{name}", [m, "--no-disturbances"], allowed,
                          setup=_writer(m, obj(edit=edit))))
    for c in cases:
        if not any(a == m for a in c.args):
            continue
        first = _setups(_writer(m, obj()), _ball_mesh())
        c.setup = _setups(first, c.setup) if c.setup else first
    return cases


def _open_mesh(folder: Path) -> None:
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    trimesh.Trimesh(mesh.vertices, mesh.faces[1:]).export(folder / "o.stl")


def _manifest(*jobs, defaults=None) -> str:
    data: dict = {"jobs": list(jobs)}
    if defaults is not None:
        data["defaults"] = defaults
    return _dump(data)


def batch_cases() -> list[Case]:
    """``plan-grasp batch``: outputs against every job's files, bad jobs, the results folder."""
    bad, man = {2}, "man.yaml"
    job = {"object": "obj.yaml", "samples": 0}
    run = ["batch", man, "--out", "r.parquet", "--workers", "1"]

    def files(*jobs, defaults=None, extra=None):
        setup = _setups(_writer(man, _manifest(*jobs, defaults=defaults)),
                        _writer("obj.yaml", _dump(_base())))
        return _setups(setup, extra) if extra else setup

    def foreign(name: str, content=None):
        def setup(folder: Path) -> None:
            (folder / "r.parquet").mkdir(exist_ok=True)
            path = folder / "r.parquet" / name
            if content is None:
                import pyarrow as pa
                import pyarrow.parquet as pq

                pq.write_table(pa.table({"x": [1, 2]}), path)
            else:
                path.write_bytes(content)
        return setup

    cases = [
        Case("batch-good", [*run, "--json", "s.json"], {0}, ("r.parquet", "s.json"),
             setup=files(job)),
        Case("batch-json-is-object", [*run, "--json", "obj.yaml"], bad, setup=files(job)),
        Case("batch-json-is-urdf", [*run, "--json", "tri_hand.urdf"], bad, setup=files(job)),
        Case("batch-json-is-manifest", [*run, "--json", man], bad, setup=files(job)),
        Case("batch-json-is-out", [*run, "--json", "r.parquet"], bad, setup=files(job)),
        Case("batch-json-is-part", [*run, "--json", "r.parquet/part-0.parquet"], bad,
             setup=files(job, extra=foreign("part-0.parquet"))),
        Case("batch-json-is-mesh", [*run, "--json", "ball.stl"], bad, setup=files(
            {"object": "mo.yaml", "samples": 0},
            extra=_setups(_writer("mo.yaml", _dump(_mesh_doc())), _ball_mesh()))),
        Case("batch-json-stdout", [*run, "--json", "-"], {0}, ("r.parquet",),
             setup=files(job), stdout_kind="json"),
        Case("batch-nul-path", [*run], {0}, ("r.parquet",),
             setup=files({"object": "a\x00b.yaml"}, job)),
        Case("batch-missing-object", [*run], {0}, ("r.parquet",),
             setup=files({"object": "none.yaml"}, job)),
        Case("batch-object-dev-zero", [*run], {0}, ("r.parquet",),
             setup=files({"object": "/dev/zero"}, job)),
        Case("batch-object-fifo", [*run], {0}, ("r.parquet",), seconds=30,
             setup=files({"object": "f.yaml"}, job, extra=lambda f: os.mkfifo(f / "f.yaml"))),
        Case("batch-object-folder", [*run], {0}, ("r.parquet",),
             setup=files({"object": "sub"}, job, extra=lambda f: (f / "sub").mkdir())),
        Case("batch-recursive-glob", [*run], {0}, ("r.parquet",),
             setup=files({"object": "**/*.yaml"})),
        Case("batch-out-is-manifest", ["batch", man, "--out", man], bad, setup=files(job)),
        Case("batch-out-is-file", ["batch", man, "--out", "obj.yaml"], bad, setup=files(job)),
        Case("batch-out-dangling-link", ["batch", man, "--out", "dl"], bad,
             setup=files(job, extra=_link("dl", "nowhere/r.parquet"))),
        Case("batch-out-proc", ["batch", man, "--out", "/proc/self/r.parquet"], bad,
             setup=files(job)),
        Case("batch-out-foreign-parquet", run, bad, setup=files(
            job, extra=foreign("foreign.parquet"))),
        Case("batch-out-junk-part", run, bad, setup=files(
            job, extra=foreign("part-000.parquet", b"PAR1junkjunk"))),
        Case("batch-out-empty-part", run, bad, setup=files(
            job, extra=foreign("part-000.parquet", b""))),
        Case("batch-out-foreign-part-schema", run, bad, setup=files(
            job, extra=foreign("part-000.parquet"))),
        Case("batch-workers-16", ["batch", man, "--out", "r.parquet", "--workers", "16"], {0},
             ("r.parquet",), setup=files(job)),
        Case("batch-workers-0", ["batch", man, "--out", "r.parquet", "--workers", "0"], bad,
             setup=files(job)),
        Case("batch-chunk-0", [*run, "--chunk", "0"], bad, setup=files(job)),
        Case("batch-search-1e12", run, bad, setup=files(dict(job, search=10**12))),
        Case("batch-samples-1e12", run, {0, 2}, ("r.parquet",),
             setup=files(dict(job, samples=10**12))),
        Case("batch-scheduler-tls", ["batch", man, "--out", "r.parquet", "--scheduler",
                                     "tls://127.0.0.1:1"], bad, seconds=20, setup=files(job)),
        Case("batch-scheduler-ucx", ["batch", man, "--out", "r.parquet", "--scheduler",
                                     "ucx://127.0.0.1:1"], bad, seconds=20, setup=files(job)),
        Case("batch-scheduler-refused", ["batch", man, "--out", "r.parquet", "--scheduler",
                                         "tcp://127.0.0.1:1"], bad, seconds=20,
             setup=files(job)),
        Case("batch-scheduler-junk", ["batch", man, "--out", "r.parquet", "--scheduler",
                                      "not an address"], bad, seconds=20, setup=files(job)),
        Case("batch-manifest-dev-zero", ["batch", "/dev/zero", "--out", "r.parquet"], bad),
        Case("batch-manifest-empty", run, bad, setup=_writer(man, "")),
        Case("batch-manifest-bomb", run, bad, setup=_writer(man, _bomb(9))),
    ]
    return cases


def random_batch_cases(n: int, seed: int = 0) -> list[Case]:
    """n seeded manifests with hostile job fields (validated before any cluster starts)."""
    rng = np.random.default_rng(seed)
    keys = ["id", "object", "hand", "model", "objective", "samples", "seed", "search"]
    out = []
    for k in range(n):
        job: dict = {"object": "obj.yaml", "samples": 0}
        edits = []
        for _ in range(int(rng.integers(1, 3))):
            key = keys[int(rng.integers(len(keys)))]
            value = HOSTILE_VALUES[int(rng.integers(len(HOSTILE_VALUES)))]
            job[key] = copy.deepcopy(value)
            edits.append(key)
        where = "defaults" if k % 5 == 0 else "job"
        text = (_manifest({"object": "obj.yaml"}, defaults={e: job[e] for e in edits
                                                            if e not in ("id", "object",
                                                                         "search")})
                if where == "defaults" else _manifest(job))
        out.append(Case(f"batch-random-{k} ({where}: {', '.join(edits)})",
                        ["batch", "man.yaml", "--out", "r.parquet", "--workers", "1"], {0, 2},
                        ("r.parquet",), seconds=40,
                        setup=_setups(_writer("man.yaml", text),
                                      _writer("obj.yaml", _dump(_base())))))
    return out


def random_search_cases(n: int, seed: int = 0) -> list[Case]:
    """n seeded mutations of the search file's search fields and options."""
    rng = np.random.default_rng(seed)
    fields = [("search", "pose_guess", "position"), ("search", "pose_guess", "rpy"),
              ("search", "pose_guess", "quaternion"), ("search", "workspace", "max_angle"),
              ("search", "workspace", "position", "min"),
              ("search", "workspace", "position", "max"), ("contacts", 0, "offset"),
              ("contacts", 1, "pad_normal"), ("contacts", 2, "target"), ("object", "mass")]
    flags = [["--top", "-1"], ["--top", "0"], ["--rank", "squeeze"], ["--safety", "1e308"],
             ["--workers", "3"], ["--seed", "5"], ["--model", "box"], ["--samples", "0"]]
    out = []
    for k in range(n):
        data = _search_doc()
        data["search"] = {"pose_guess": {"position": [0.0, 0.0, 0.1]},
                          "workspace": {"position": {"min": [-0.1, -0.1, 0.0],
                                                     "max": [0.1, 0.1, 0.2]},
                                        "max_angle": 3.0}}
        path = fields[int(rng.integers(len(fields)))]
        value = copy.deepcopy(HOSTILE_VALUES[int(rng.integers(len(HOSTILE_VALUES)))])
        node = data
        for key in path[:-1]:
            node = node[key]
        if path[-1] == "quaternion":
            node.pop("rpy", None)
        node[path[-1]] = value
        flag = flags[int(rng.integers(len(flags)))]
        out.append(Case(f"search-random-{k} ({'.'.join(map(str, path))}, {' '.join(flag)})",
                        ["s.yaml", "--search", "2", "--workers", "1", "--samples", "20", *flag],
                        setup=_writer("s.yaml", _dump(data))))
    return out


def api_cases() -> list[Case]:
    """Bad arguments at the public entry points: each must raise the package's error."""
    tri, urdf = "'tri.yaml'", "'tri_hand.urdf'"
    scene = f"gp.load_scene({tri})"
    grasp = f"gp.build_grasp(gp.load_hand({urdf}), {scene})"
    calls = [
        f"gp.plan({urdf}, {tri}, samples=1.5)",
        f"gp.plan({urdf}, {tri}, samples=True)",
        f"gp.plan({urdf}, {tri}, samples=-1)",
        f"gp.plan({urdf}, {tri}, samples=10**12)",
        f"gp.plan({urdf}, {tri}, samples='100')",
        f"gp.plan({urdf}, {tri}, seed=1.5)",
        f"gp.plan({urdf}, {tri}, seed=-1)",
        f"gp.plan({urdf}, {tri}, seed='0')",
        f"gp.plan({urdf}, {tri}, model='bogus')",
        f"gp.plan({urdf}, {tri}, model=None)",
        f"gp.plan({urdf}, {tri}, objective='x')",
        f"gp.plan({urdf}, {tri}, backend='y')",
        f"gp.plan({urdf}, {tri}, alpha_target=0, objective='min_force')",
        f"gp.plan({urdf}, {tri}, alpha_target=float('nan'), objective='min_force')",
        f"gp.plan({urdf}, {tri}, robust_set='sphere')",
        f"gp.plan({urdf}, {tri}, options={{'model': 'linear'}})",
        f"gp.plan({urdf}, 'missing.yaml')",
        f"gp.plan({urdf}, 42)",
        f"gp.plan({urdf}, {{'robot': 1}})",
        f"gp.plan(42, {tri})",
        f"gp.plan('no_such_robot', {tri})",
        f"gp.plan({urdf}, '/dev/zero')",
        f"gp.analyse({urdf}, {tri}, samples=2**70)",
        f"gp.analyse({urdf}, {tri}, disturbances='yes')",
        "gp.load_scene(None)",
        "gp.load_scene(3.5)",
        "gp.load_scene(b'robot: x')",
        "gp.load_scene([1, 2])",
        "gp.load_scene({'contacts': 'x'})",
        "gp.load_scene('.')",
        "gp.load_hand(None)",
        "gp.load_hand(3)",
        "gp.load_hand('')",
        "gp.load_hand('tri.yaml')",
        "gp.load_hand('/dev/zero')",
        f"gp.build_grasp(gp.load_hand({urdf}), {scene}, q=[0.0])",
        f"gp.build_grasp(gp.load_hand({urdf}), {scene}, q='x')",
        f"gp.build_grasp(gp.load_hand({urdf}), {scene}, q=np.full(9, np.nan))",
        f"gp.build_grasp({urdf}, 'missing.yaml')",
        f"gp.optimize_forces({grasp}, model='bogus')",
        f"gp.optimize_forces({grasp}, objective=3)",
        f"gp.optimize_forces({grasp}, backend='nope')",
        "gp.optimize_forces('not a grasp')",
        "gp.optimize_forces(None)",
        f"gp.search_grasps({urdf}, {tri}, 2, seed=1.5)",
        f"gp.search_grasps({urdf}, {tri}, 2, seed=-1)",
        f"gp.search_grasps({urdf}, {tri}, True)",
        f"gp.search_grasps({urdf}, {tri}, 2.0)",
        f"gp.search_grasps({urdf}, {tri}, 10**20)",
        f"gp.search_grasps({urdf}, {tri}, 2, workers=0)",
        f"gp.search_grasps({urdf}, {tri}, 2, workers='2')",
        f"gp.search_grasps({urdf}, {tri}, 2, safety=float('inf'), rank='squeeze')",
        f"gp.search_grasps({urdf}, {tri}, 2, samples=0.5)",
        f"gp.search_grasps({urdf}, {tri}, 2, model='bogus')",
        f"gp.search_grasps({urdf}, {tri}, 2, rank='x')",
        f"gp.search_grasps({urdf}, {tri}, 2, progress=3)",
        "gp.make_contact('bogus')",
        "gp.make_contact('soft', fingertip_radius=-1)",
        "gp.make_contact('soft', friction=0.5)",
        "gp.make_contact('soft', modulus=float('nan'))",
        "gp.make_contact('very_soft', radius='x')",
        "gp.make_contact('very_soft', thickness=float('inf'))",
        "gp.make_contact('soft', poisson=0.7)",
        "gp.analysis.disturbances.sample_wrenches(1.0, 0.05, -5)",
        "gp.analysis.disturbances.sample_wrenches(1.0, 0.05, 10**12)",
        "gp.analysis.disturbances.sample_wrenches(float('nan'), 0.05, 10)",
        "gp.analysis.disturbances.sample_wrenches(1.0, 0.05, 10, seed=1.5)",
        "gp.analysis.disturbances.sample_wrenches('a', 0.05, 10)",
        "gp.analysis.disturbances.vertex_wrenches(1.0, 0.05, kind='sphere')",
        "gp.Coulomb(-1)",
        "gp.Coulomb(float('nan'))",
        "gp.Coulomb('x')",
        "gp.PowerLaw(1.0, 2.0)",
        "gp.ForceLimits(max_normal=-1)",
        "gp.ForceLimits(max_normal=float('nan'))",
        "gp.mechanics.slip.surface_of(gp.SoftContact(), 'bogus')",
        "gp.mechanics.slip.surface_of(gp.SoftContact(), 'ellipse', n_facets=0)",
    ]
    search = _dump(_search_doc())
    return [Case(f"api: {call}", [], {0}, api=call,
                 setup=_setups(_writer("tri.yaml", _dump(_base())), _writer("s.yaml", search)))
            for call in calls]


def surfaces_corpus(random_search: int = 40, random_batch: int = 40, seed: int = 0
                    ) -> list[Case]:
    """The second round's corpus: search, meshes, batch, outputs and the API."""
    return (search_cases() + mesh_cases() + batch_cases() + api_cases()
            + random_search_cases(random_search, seed) + random_batch_cases(random_batch, seed))


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def _snapshot(folder: Path) -> dict[str, str]:
    out = {}
    for path in folder.rglob("*"):
        if path.is_symlink():
            out[str(path.relative_to(folder))] = "-> " + os.readlink(path)
        elif path.is_file():
            out[str(path.relative_to(folder))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def run_case(case: Case, folder: Path) -> Outcome:
    """Run one case in ``folder`` (created fresh), in a child process under the limits."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    shutil.copy(URDF, folder / "tri_hand.urdf")
    if case.setup:
        case.setup(folder)
    before = _snapshot(folder)
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env.pop("GRASP_PLANNER_DEBUG", None)
    start = time.perf_counter()
    with open(folder.parent / f"{folder.name}.out", "w+") as out, \
            open(folder.parent / f"{folder.name}.err", "w+") as err:
        command = (["-c", API_WRAPPER.format(call=case.api)] if case.api is not None
                   else ["-m", "grasp_planner.cli", *case.args])
        proc = subprocess.Popen([sys.executable, *command],
                                cwd=folder, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                                env=env, preexec_fn=_limit_memory, start_new_session=True)
        # the whole process group: a worker pool left behind would outlive the case
        timer = threading.Timer(TIMEOUT, _kill_group, (proc.pid,))
        timer.start()
        _, status, usage = os.wait4(proc.pid, 0)
        timer.cancel()
        proc.returncode = os.waitstatus_to_exitcode(status)
        time.sleep(0.2)  # let a pool's workers see their parent's end
        leftover = _alive(proc.pid)
        _kill_group(proc.pid)  # what the case left running (its pool, its cluster) ends here
        seconds = time.perf_counter() - start
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    after = _snapshot(folder)
    changed = sorted(k for k in before.keys() | after.keys()
                     if before.get(k) != after.get(k) and not _is_output(k, case.outputs))
    return Outcome(case, proc.returncode, stdout, stderr, seconds, usage.ru_maxrss * 1024,
                   changed, leftover)


def _kill_group(pid: int) -> None:
    try:
        os.killpg(pid, 9)
    except OSError:
        pass


def _alive(pgid: int) -> bool:
    """Whether a process of the group ``pgid`` still runs (the leader is already reaped); a
    zombie waiting for init to reap it has ended."""
    for stat_file in Path("/proc").glob("[0-9]*/stat"):
        try:
            # "pid (comm) state ppid pgrp ...": comm may hold spaces, so split after ')'
            fields = stat_file.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            return True
    return False


def _is_output(name: str, outputs: tuple[str, ...]) -> bool:
    return any(name == o or name.startswith(o.rstrip("/") + "/") for o in outputs)


#: An API case's child: the call's outcome as one line on standard output.
API_WRAPPER = """
import sys, warnings
warnings.simplefilter("ignore")
import numpy as np
import grasp_planner as gp
from grasp_planner.errors import GraspPlannerError
try:
    {call}
except GraspPlannerError as exc:
    text = str(exc)
    print("package-error" if "\\n" not in text and text else "multi-line-or-empty",
          type(exc).__name__ + ":", text.replace("\\n", " ")[:200])
except BaseException as exc:
    print("foreign", type(exc).__name__ + ":", str(exc).replace("\\n", " ")[:200])
else:
    print("returned")
"""


def run_corpus(cases: list[Case], workdir: Path, workers: int = 2) -> list[Outcome]:
    with ThreadPoolExecutor(workers) as pool:
        return list(pool.map(lambda ic: run_case(ic[1], workdir / f"case{ic[0]}"),
                             enumerate(cases)))


def summary(outcomes: list[Outcome]) -> str:
    codes = collections.Counter(o.code for o in outcomes)
    bad = [o for o in outcomes if o.problems()]
    tracebacks = sum("Traceback" in o.stdout + o.stderr for o in outcomes)
    clobbered = sum(bool(o.changed) for o in outcomes)
    slow = max(outcomes, key=lambda o: o.seconds)
    big = max(outcomes, key=lambda o: o.max_rss)
    return (f"{len(outcomes)} cases; exit codes {dict(sorted(codes.items()))}; "
            f"contract broken: {len(bad)}; tracebacks: {tracebacks}; files clobbered: "
            f"{clobbered}; worst time {slow.seconds:.2f} s ({slow.case.name}); worst memory "
            f"{big.max_rss / 2**20:.0f} MiB max RSS ({big.case.name}) under a "
            f"{MEMORY_LIMIT / 2**30:g} GiB address-space limit")


@pytest.mark.slow
def test_hostile_corpus(tmp_path):
    outcomes = run_corpus(fixed_cases() + random_cases(12, seed=8), tmp_path)
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)
    failures = {o.case.name: (o.problems(), o.stderr[:300]) for o in outcomes if o.problems()}
    assert not failures, failures
    codes = collections.Counter(o.code for o in outcomes)
    assert codes[2] >= 30 and codes[0] >= 2 and codes[1] >= 1  # the corpus covers the classes


@pytest.mark.slow
def test_surfaces_corpus(tmp_path):
    """The second round's fixed search and mesh cases and a few random searches; the batch
    and API cases (their classes are tested in-process by test_batch_hardening.py and
    test_api_hardening.py) and the whole corpus run from the command line (see the module
    docstring)."""
    outcomes = run_corpus(search_cases() + mesh_cases() + random_search_cases(4, seed=3),
                          tmp_path)
    failures = {o.case.name: (o.problems(), o.stderr[:300]) for o in outcomes if o.problems()}
    assert not failures, failures


if __name__ == "__main__":  # pragma: no cover
    import tempfile

    parser = argparse.ArgumentParser(description="run the hostile corpus and print its counts")
    parser.add_argument("--random", type=int, default=12, help="random mutations (default 12)")
    parser.add_argument("--seed", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--surfaces", type=int, metavar="N", default=0,
                        help="also the second round's corpus with N random search and N "
                             "random batch cases")
    parser.add_argument("--only-surfaces", action="store_true",
                        help="the second round's corpus alone")
    parser.add_argument("--match", help="only the cases whose name contains this")
    opts = parser.parse_args()
    corpus = [] if opts.only_surfaces else fixed_cases() + random_cases(opts.random, opts.seed)
    if opts.surfaces or opts.only_surfaces:
        corpus += surfaces_corpus(opts.surfaces, opts.surfaces, opts.seed)
    if opts.match:
        corpus = [c for c in corpus if opts.match in c.name]
    with tempfile.TemporaryDirectory() as tmp:
        results = run_corpus(corpus, Path(tmp), opts.workers)
    for o in results:
        if o.problems():
            print(f"FAIL {o.case.name}: {o.problems()} {o.stderr[:300]!r}")
    print(summary(results))
