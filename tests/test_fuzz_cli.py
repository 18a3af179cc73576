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
FIFOs, folders, alias bombs, huge values and counts, output paths that are inputs, bad
URDFs, solver-breaking coefficients, bad options) plus seeded random mutations of the
tri_hand object file (values swapped for hostile ones, keys deleted or invented,
contacts duplicated). Run it alone for the corpus statistics::

    python tests/test_fuzz_cli.py --random 200
"""

from __future__ import annotations

import argparse
import collections
import copy
import hashlib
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
    outputs: tuple[str, ...] = ()
    setup: object = None  # callable(folder) creating extra files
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

    def problems(self) -> list[str]:
        out = []
        if self.code not in self.case.allowed:
            out.append(f"exit {self.code} not in {sorted(self.case.allowed)}")
        text = self.stdout + self.stderr
        if "Traceback" in text:
            out.append("traceback")
        if "internal error" in self.stderr:
            out.append("internal error")
        if self.code == 2:
            lines = self.stderr.strip().splitlines()
            if len(lines) != 1 or not lines[0].startswith("plan-grasp: error: "):
                out.append(f"{len(lines)} stderr lines: {self.stderr[:300]!r}")
            elif self.case.says not in lines[0]:
                out.append(f"the error does not say {self.case.says!r}")
        if self.code == 3 and "status: failed" not in self.stdout:
            out.append("exit 3 without status: failed")
        if self.changed:
            out.append(f"changed {self.changed}")
        if self.seconds > TIMEOUT:
            out.append(f"timed out after {self.seconds:.0f} s")
        return out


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
    for c in cases:
        c.setup = _setups(_writer(err, good), c.setup) if c.setup else _writer(err, good)
    return cases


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
        proc = subprocess.Popen([sys.executable, "-m", "grasp_planner.cli", *case.args],
                                cwd=folder, stdout=out, stderr=err, stdin=subprocess.DEVNULL,
                                env=env, preexec_fn=_limit_memory)
        timer = threading.Timer(TIMEOUT, proc.kill)
        timer.start()
        _, status, usage = os.wait4(proc.pid, 0)
        timer.cancel()
        proc.returncode = os.waitstatus_to_exitcode(status)
        seconds = time.perf_counter() - start
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    after = _snapshot(folder)
    changed = sorted(k for k in before.keys() | after.keys()
                     if before.get(k) != after.get(k) and k not in case.outputs)
    return Outcome(case, proc.returncode, stdout, stderr, seconds, usage.ru_maxrss * 1024,
                   changed)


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


def test_hostile_corpus(tmp_path):
    outcomes = run_corpus(fixed_cases() + random_cases(12, seed=8), tmp_path)
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)
    failures = {o.case.name: (o.problems(), o.stderr[:300]) for o in outcomes if o.problems()}
    assert not failures, failures
    codes = collections.Counter(o.code for o in outcomes)
    assert codes[2] >= 30 and codes[0] >= 2 and codes[1] >= 1  # the corpus covers the classes


if __name__ == "__main__":  # pragma: no cover
    import tempfile

    parser = argparse.ArgumentParser(description="run the hostile corpus and print its counts")
    parser.add_argument("--random", type=int, default=12, help="random mutations (default 12)")
    parser.add_argument("--seed", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    opts = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        results = run_corpus(fixed_cases() + random_cases(opts.random, opts.seed), Path(tmp),
                             opts.workers)
    for o in results:
        if o.problems():
            print(f"FAIL {o.case.name}: {o.problems()} {o.stderr[:300]!r}")
    print(summary(results))
