"""Hostile inputs, one test per class of failure: wrong verdicts, clobbered files,
unbounded resources, tracebacks and unhelpful messages.

Most run ``plan-grasp`` in-process (``cli.main``), which is what the entry point runs;
the few that need a real standard output or file descriptor run it in a subprocess.
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml

import grasp_planner as gp
from grasp_planner.analysis.kinematics import build_grasp
from grasp_planner.cli import command as cli
from grasp_planner.errors import InputError, ResourceError, printable, quote
from grasp_planner.mechanics.contact import PointContact
from grasp_planner.mechanics.friction import Coulomb
from grasp_planner.mechanics.grasp import ForceLimits, Grasp
from grasp_planner.optimize import optimize_forces

ROOT = Path(__file__).resolve().parents[2]
SPHERE = ROOT / "robots" / "allegro_sphere.yaml"
TRI = ROOT / "robots" / "tri_hand_sphere.yaml"


def plan_grasp(capsys, *args) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``plan-grasp args`` run in-process."""
    code = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def edited(tmp_path: Path, edit, source: Path = SPHERE, name: str = "edited.yaml") -> Path:
    data = yaml.safe_load(source.read_text())
    edit(data)
    if source == TRI:
        data["robot"] = str(ROOT / "robots" / "tri_hand.urdf")
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


# ---------------------------------------------------------------- wrong verdicts


def test_the_same_frame_twice_is_an_input_error(capsys, tmp_path):
    """Two contacts on link_3.0_tip used to double its force limits and report holds."""
    path = edited(tmp_path, lambda d: d["contacts"].append(dict(d["contacts"][0])))
    code, _, err = plan_grasp(capsys, path, "--no-disturbances")
    line = one_line_error(err)
    assert code == 2 and "contacts[4].frame" in line and "contacts[0]" in line
    assert "distinct_patch" in line


def test_distinct_patches_share_the_normal_force_limit():
    """A floor finger as two patches under the COM carries m g = 1.5 f_max: each patch
    alone could (0.75 f_max), their shared limit Σ f_n ≤ f_max cannot."""
    fmax, mg = 10.0, 15.0
    points = [[0.01, 0.0, -0.03], [-0.01, 0.0, -0.03]]
    normals = [[0.0, 0.0, 1.0]] * 2
    models = [PointContact(Coulomb(0.5))] * 2
    w = [0.0, 0.0, -mg, 0.0, 0.0, 0.0]
    apart = Grasp.from_contacts(points, normals, models, np.zeros(3), w,
                                limits=ForceLimits(0.2, fmax))
    shared = Grasp.from_contacts(points, normals, models, np.zeros(3), w,
                                 limits=ForceLimits(0.2, fmax, shared_normal=((0, 1),)))
    sol = optimize_forces(apart, objective="max_margin")
    assert sol.feasible and sol.forces[[2, 5]] == pytest.approx([mg / 2, mg / 2], rel=1e-6)
    sol = optimize_forces(shared, objective="max_margin")
    assert sol.status == "infeasible" and sol.forces is None


def test_distinct_patches_in_the_file_share_the_limit(tmp_path):
    def edit(d):
        second = dict(d["contacts"][0], offset=[0.0104, 0.0007, 0.0062], distinct_patch=True)
        d["contacts"][0]["distinct_patch"] = True
        d["contacts"].append(second)

    scene = gp.load_scene(edited(tmp_path, edit))
    grasp = build_grasp(gp.load_hand("allegro_right_hand"), scene)
    assert grasp.limits.shared_normal == ((0, 4),)
    report = gp.plan("allegro_right_hand", scene, disturbances=False)
    fn = [c.force[2] for c in report.contacts]
    assert fn[0] + fn[4] <= scene.max_normal_force * (1 + 1e-6)


def test_without_a_shape_the_report_says_contacts_were_not_checked(tmp_path):
    """An object 1 m from every fingertip: nothing can check the object; the report says
    so. The points are still checked on the fingertips (10 mm tip spheres): at the tip
    centres (offset 0) the file is refused, on the spheres facing n it is planned."""
    import pinocchio as pin

    normals = {1: [0, 1, 0.3], 2: [-0.8, -0.5, 0.3], 3: [0.8, -0.5, 0.3]}
    data = {"robot": str(ROOT / "robots" / "tri_hand.urdf"),
            "object": {"name": "far", "mass": 0.05, "pose": {"position": [1.0, 1.0, 1.0]}},
            "contacts": [{"frame": f"f{i}_tip", "model": "point", "normal": n}
                         for i, n in normals.items()]}
    path = tmp_path / "far.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match=r"contacts\[0\]\.offset: the contact point of "
                       r"f1_tip is 10 mm inside the fingertip's surface"):
        gp.plan(None, path, disturbances=False)
    hand = gp.load_hand(data["robot"])
    q = gp.load_scene(path).configuration_for(hand)
    mdata = pin.Data(hand.model)
    pin.framesForwardKinematics(hand.model, mdata, q)
    for spec in data["contacts"]:
        n = np.asarray(spec["normal"], float)
        R = mdata.oMf[hand.frame_id(spec["frame"])].rotation
        spec["offset"] = (R.T @ (0.01 * n / np.linalg.norm(n))).tolist()
    path.write_text(yaml.safe_dump(data))
    report = gp.plan(None, path, disturbances=False)
    assert report.contact_check == "fingertip_only"
    assert any("not checked against the object" in note for note in report.notes)
    assert report.to_dict()["contact_check"] == "fingertip_only"
    assert gp.plan(None, TRI, disturbances=False).contact_check == "surface"


@pytest.mark.parametrize("mu", ["1e9", "1e12"])
def test_a_huge_friction_coefficient_holds(capsys, tmp_path, mu):
    """μ = 1e12 made Clarabel declare the bounded program unbounded, μ = 1e9 stall.

    The program clamps κ at KAPPA_PROGRAM_MAX; the verifier judges with the true μ, so the
    reported α is the true one: tiny, and its margin is about μ times the normal force.
    """
    path = tmp_path / "mu.yaml"
    path.write_text(SPHERE.read_text().replace("mu: 0.8", f"mu: {mu}"))
    code, out, _ = plan_grasp(capsys, path, "--no-disturbances", "--json", "-")
    data = json.loads(out)
    assert code == 0 and data["status"] == "holds"
    # the linear model's α = (‖f_t‖ + A |m_n|) / (μ f_n), recomputed with the file's μ
    for c in data["contacts"]:
        f = c["force"]
        assert c["mu"] == pytest.approx(float(mu), rel=1e-12)
        expected = (np.hypot(f[0], f[1]) + c["A"] * abs(f[3])) / (float(mu) * f[2])
        assert c["alpha"] == pytest.approx(expected, rel=1e-9)
        assert c["alpha"] < 1e-6


def _failing_solve(self):
    from grasp_planner.optimize.step import StepResult
    return StepResult("failed", None, float("nan"), 7, 0.0, "NumericalError")


def _unbounded_solve(self):
    from grasp_planner.optimize.step import StepResult
    return StepResult("unbounded", None, float("nan"), 7, 0.0, "DualInfeasible")


def test_a_solver_failure_is_failed_exit_3_never_infeasible(capsys, monkeypatch):
    """A numerical failure of the backend is no verdict on the grasp: failed, exit 3."""
    from grasp_planner.optimize import clarabel_backend
    monkeypatch.setattr(clarabel_backend.ClarabelStep, "solve", _failing_solve)
    code, out, _ = plan_grasp(capsys, SPHERE, "--no-disturbances")
    assert code == 3 == gp.report.document.EXIT_CODES["failed"]
    assert "status: failed" in out and "infeasible" not in out
    assert "NumericalError" in out


def test_unbounded_with_a_finite_force_limit_is_not_blamed_on_it(capsys, monkeypatch):
    """max_normal_force: 15 bounds every force: "unbounded" is then a numerical failure."""
    from grasp_planner.optimize import clarabel_backend
    monkeypatch.setattr(clarabel_backend.ClarabelStep, "solve", _unbounded_solve)
    code, out, _ = plan_grasp(capsys, SPHERE, "--no-disturbances")
    assert code == 3 and "status: failed" in out
    assert "infinite?" not in out and "max_normal_force = 15 N" in out


def test_slips_reports_the_best_achievable_alpha(tmp_path):
    """μ = 0.05 on the ball: a balance within the limits exists, friction cannot hold it."""
    path = tmp_path / "low.yaml"
    path.write_text(SPHERE.read_text().replace("mu: 0.8", "mu: 0.05"))
    report = gp.plan(None, path, disturbances=False)
    assert report.status == "slips" and report.exit_code == 1
    assert report.best_max_alpha == pytest.approx(report.max_alpha) and report.max_alpha > 1
    # α scales as 1/μ for the same forces: 16 times the μ = 0.8 optimum at most
    held = gp.plan(None, SPHERE, disturbances=False)
    assert report.max_alpha >= held.max_alpha * 0.8 / 0.05 * (1 - 1e-6)
    # another objective slips too, and still reports the smallest achievable max α
    other = gp.plan(None, path, objective="max_margin", disturbances=False)
    assert other.status == "slips"
    assert other.best_max_alpha == pytest.approx(report.max_alpha, rel=1e-5)


def test_min_force_that_cannot_meet_its_target_reports_min_alpha_forces(tmp_path):
    path = tmp_path / "low.yaml"
    path.write_text(SPHERE.read_text().replace("mu: 0.8", "mu: 0.05"))
    report = gp.plan(None, path, objective="min_force", disturbances=False)
    assert report.status == "slips" and report.best_max_alpha > 1
    assert any("minimise max α instead" in note for note in report.notes)


# ---------------------------------------------------------------- files


@pytest.mark.parametrize("flag_args, expected", [
    (lambda p: ["--json", p["object"]], "is an input"),
    (lambda p: ["--json", p["urdf"]], "is an input"),
    (lambda p: ["--json", p["out"], "--plot", p["out"]], "also the --json output"),
    (lambda p: ["--json", p["dir"]], "is a folder"),
    (lambda p: ["--json", str(p["dir"]) + "/"], "is a folder"),
    (lambda p: ["--json", str(p["dir"]) + "/new/r.json"], "does not exist"),
    (lambda p: ["--json", str(p["dir"].parent / "nodir") + "/"], "names a folder"),
    (lambda p: ["--plot", ""], "empty path"),
])
def test_bad_output_paths_are_refused_and_nothing_changes(capsys, tmp_path, flag_args, expected):
    urdf = tmp_path / "tri_hand.urdf"
    urdf.write_bytes((ROOT / "robots" / "tri_hand.urdf").read_bytes())
    obj = edited(tmp_path, lambda d: None, TRI, "object.yaml")
    obj.write_text(obj.read_text().replace(str(ROOT / "robots" / "tri_hand.urdf"),
                                           "tri_hand.urdf"))
    (tmp_path / "adir").mkdir()
    paths = {"object": obj, "urdf": urdf, "out": tmp_path / "out.json", "dir": tmp_path / "adir"}
    before = {p: p.read_bytes() for p in (obj, urdf)}
    code, out, err = plan_grasp(capsys, obj, "--no-disturbances", *flag_args(paths))
    assert code == 2 and expected in one_line_error(err) and out == ""
    assert {p: p.read_bytes() for p in (obj, urdf)} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "object.yaml", "tri_hand.urdf"]


def test_devices_and_links_are_written_in_place(capsys, tmp_path):
    """Through a link to /dev/null: a rename would replace the link (and, given the device
    path itself, the system's /dev/null — so the test never names it directly)."""
    link = tmp_path / "to_null"
    link.symlink_to(os.devnull)
    for flag in ("--json", "--plot"):
        code, _, err = plan_grasp(capsys, TRI, "--no-disturbances", flag, link)
        assert code == 0, err
        assert link.is_symlink() and os.readlink(link) == os.devnull
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_text()))
    reader.start()
    code, _, err = plan_grasp(capsys, TRI, "--no-disturbances", "--json", fifo)
    reader.join(timeout=30)
    assert code == 0 and stat.S_ISFIFO(fifo.stat().st_mode) and '"status": "holds"' in received[0]
    real = tmp_path / "real.json"
    real.write_text("old")
    (tmp_path / "via_link.json").symlink_to(real)
    code, _, _ = plan_grasp(capsys, TRI, "--no-disturbances", "--json", tmp_path / "via_link.json")
    assert code == 0
    assert (tmp_path / "via_link.json").is_symlink() and '"status": "holds"' in real.read_text()


def test_reports_get_the_permissions_of_the_umask(capsys, tmp_path):
    old = os.umask(0o027)
    try:
        out = tmp_path / "r.json"
        assert plan_grasp(capsys, TRI, "--no-disturbances", "--json", out)[0] == 0
        assert stat.S_IMODE(out.stat().st_mode) == 0o640
        out.chmod(0o604)  # a file replaced keeps its permissions
        assert plan_grasp(capsys, TRI, "--no-disturbances", "--json", out)[0] == 0
        assert stat.S_IMODE(out.stat().st_mode) == 0o604
    finally:
        os.umask(old)
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary left


def test_only_regular_files_of_bounded_size_are_read(capsys, tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # nobody writes: reading would hang forever
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (gp.files.MAX_OBJECT_FILE + 1))
    for path, expected in ((os.devnull, "not a regular file"), ("/dev/zero", "not a regular file"),
                           (fifo, "not a regular file"), (big, "too large"),
                           (tmp_path, "is a folder")):
        code, _, err = plan_grasp(capsys, "allegro_right_hand", path)
        assert code == 2 and expected in one_line_error(err)


# ---------------------------------------------------------------- bounded resources


def test_a_yaml_alias_bomb_is_refused_before_it_is_built(capsys, tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    path = tmp_path / "bomb.yaml"
    path.write_text("\n".join(lines) + "\n")  # 10⁹ leaves
    code, _, err = plan_grasp(capsys, path)
    assert code == 2 and "too many YAML nodes" in one_line_error(err)
    path.write_text("&a [*a]\n")  # a self-referencing alias
    assert plan_grasp(capsys, path)[0] == 2


def test_values_quoted_in_messages_are_cut_short(capsys, tmp_path):
    huge = "x" * 2_000_000
    path = tmp_path / "big_normal.yaml"
    path.write_text(SPHERE.read_text().replace("normal: auto", f"normal: [{huge}, 1, 2]", 1))
    code, _, err = plan_grasp(capsys, path)
    assert code == 2 and "contacts[0].normal" in err and len(err) < 400
    assert len(quote(list(range(10**6)))) <= 60 and len(quote("y" * 10**6)) <= 60


def test_huge_sample_counts_are_refused_against_the_memory(capsys, monkeypatch):
    from grasp_planner.analysis import planner

    code, _, err = plan_grasp(capsys, TRI, "--samples", 10**12)
    assert code == 2 and "--samples" in one_line_error(err) and "GiB" in err
    monkeypatch.setattr(planner, "available_memory", lambda: 2**30)
    limit = 2**30 // 2 // planner.BYTES_PER_SAMPLE
    assert planner.check_samples(limit) == limit
    with pytest.raises(ResourceError):
        planner.check_samples(limit + 1)
    with pytest.raises(InputError):
        planner.check_samples(float("inf"))


def test_too_many_contacts_are_refused(capsys, tmp_path):
    def edit(d):
        d["contacts"] = [dict(d["contacts"][0], offset=[i * 1e-4, 0, 0], distinct_patch=True)
                         for i in range(65)]

    code, _, err = plan_grasp(capsys, edited(tmp_path, edit, TRI))
    assert code == 2 and "at most 64 contacts" in one_line_error(err)


# ---------------------------------------------------------------- messages


@pytest.mark.parametrize("args, expected", [
    (["--seed", "-1"], "--seed: must be >= 0"),
    (["--alpha-target", "inf", "--objective", "min_force"], "finite number > 0 (got inf)"),
    (["--samples", "1e8"], "invalid int value"),
    (["--bogus"], "unrecognized arguments: --bogus"),
    (["--model", "nope"], "invalid choice"),
])
def test_option_errors_are_one_line(capsys, args, expected):
    code, out, err = plan_grasp(capsys, TRI, *args)
    line = one_line_error(err)
    assert code == 2 and expected in line and line.startswith("plan-grasp: error: ")
    assert "usage:" not in err and out == ""


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_messages_say_what_the_user_means(capsys, tmp_path):
    cases = [
        ([_write(tmp_path, "empty.yaml", "# nothing\n")], "is empty"),
        ([tmp_path, SPHERE], "is a folder"),
        ([_write(tmp_path, "bare.urdf", '<robot name="x"><link name="a"/></robot>'), SPHERE],
         "no movable joints"),
        ([_write(tmp_path, "c.yaml", SPHERE.read_text().replace(
            "contacts:\n- frame", "contacts:\n- 5\n- frame", 1))],
         "contacts[0]: must be a mapping"),
        ([_write(tmp_path, "m.yaml", SPHERE.read_text().replace(
            "min_normal_force: 0.5", "min_normal_force: 0"))],
         "m.yaml: limits.min_normal_force: must be > 0 for objective min_alpha"),
    ]
    (tmp_path / "adir").mkdir()
    cases.append(([tmp_path / "adir", SPHERE], "a folder, not a URDF"))
    for args, expected in cases:
        code, _, err = plan_grasp(capsys, *args, "--no-disturbances")
        line = one_line_error(err)
        assert code == 2 and expected in line, line
        assert "Spec" not in line and "NoneType" not in line and "did you mean" not in line


def test_control_characters_are_escaped(capsys, tmp_path):
    path = _write(tmp_path, "ctrl.yaml", SPHERE.read_text().replace(
        "frame: link_3.0_tip", 'frame: "link_3\\x1b[2J\\n"', 1))
    code, _, err = plan_grasp(capsys, path)
    assert code == 2 and "\x1b" not in err and "\\x1b[2J" in one_line_error(err)
    assert printable("a\tb\x00") == "a\\tb\\x00"


def test_urdf_parser_chatter_is_folded_into_the_message(capfd, tmp_path):
    bad = _write(tmp_path, "bad.urdf", '<robot name="x"><link name="a"/><joint name="j" '
                 'type="revolute"><parent link="a"/><child link="b"/></joint></robot>')
    code = cli.main([str(bad), str(SPHERE)])
    _, err = capfd.readouterr()  # file-descriptor level: urdfdom writes to fd 2 itself
    line = one_line_error(err)
    assert code == 2 and "does not specify limits" in line and "joint.cpp" not in err


@pytest.mark.parametrize("json_flag", [[], ["--json", "-"]])
def test_a_full_disk_on_standard_output_is_one_line(tmp_path, json_flag):
    """stdout on /dev/full: the table (or the JSON) cannot be written; one line, exit 2."""
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "grasp_planner.cli", str(TRI), *json_flag,
                               "--no-disturbances"], stdout=full, stderr=subprocess.PIPE,
                              text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    # with --json - the table goes to standard error by design; the error is the last line
    err = proc.stderr if not json_flag else proc.stderr.strip().splitlines()[-1]
    assert "No space left on device" in one_line_error(err)


def test_an_unexpected_error_is_one_line_exit_3(capsys, monkeypatch):
    from grasp_planner.analysis import planner

    def boom(*args, **kwargs):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(planner, "analyse", boom)
    code, _, err = plan_grasp(capsys, TRI)
    assert code == 3 and "internal error: ZeroDivisionError: boom" in one_line_error(err)
