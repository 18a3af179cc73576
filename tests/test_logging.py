"""Logging: the package logs through ``grasp_planner``; ``-q``/``-v`` set what the CLI prints."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest

import grasp_planner as gp
from grasp_planner.cli import command as cli

ROOT = Path(__file__).resolve().parents[1]
SPHERE = ROOT / "robots" / "tri_hand_sphere.yaml"
RUN = [str(SPHERE), "--samples", "50"]


def test_the_library_logs_to_the_package_logger_without_a_handler(caplog):
    assert not logging.getLogger("grasp_planner").handlers
    with caplog.at_level(logging.DEBUG, logger="grasp_planner"):
        report = gp.plan(None, SPHERE, samples=50)
    records = [r for r in caplog.records if r.name.startswith("grasp_planner.")]
    info = [r.getMessage() for r in records if r.levelno == logging.INFO]
    assert len(info) == 1 and f"{report.status}, max alpha {report.max_alpha:.4g}" in info[0]
    assert any(r.levelno == logging.DEBUG and "disturbances: 50 samples" in r.getMessage()
               for r in records)


def test_default_prints_the_table_and_no_log_line(capsys):
    assert cli.main(RUN) == 0
    out, err = capsys.readouterr()
    assert "status: holds" in out and err == ""


def test_verbose_logs_info_on_stderr_and_very_verbose_debug(capsys):
    assert cli.main([*RUN, "-v"]) == 0
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert "status: holds" in out  # the table is unchanged
    assert lines and all(line.startswith("plan-grasp: info: grasp_planner.") for line in lines)
    assert any("ball with tri_hand: holds" in line for line in lines)
    assert cli.main([*RUN, "-vv"]) == 0
    debug = capsys.readouterr().err.splitlines()
    assert any(line.startswith("plan-grasp: debug: grasp_planner.analysis.planner: forces: optimal")
               for line in debug)
    assert len(debug) > len(lines)


def test_quiet_prints_nothing_but_writes_the_outputs(tmp_path, capsys):
    report = tmp_path / "report.json"
    assert cli.main([*RUN, "-q", "--json", str(report)]) == 0
    assert capsys.readouterr() == ("", "")
    assert json.loads(report.read_text())["status"] == "holds"


def test_quiet_still_prints_errors_and_the_exit_code(tmp_path, capsys):
    assert cli.main([str(tmp_path / "missing.yaml"), "-q"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("plan-grasp: error: ") and len(err.splitlines()) == 1
    assert cli.main([*RUN, "-q", "-v"]) == 2
    assert "not allowed with" in capsys.readouterr().err


def test_the_cli_leaves_logging_as_it_found_it(capsys):
    logger = logging.getLogger("grasp_planner")
    before = (logger.level, list(logger.handlers))
    assert cli.main([*RUN, "-vv"]) == 0
    assert (logger.level, list(logger.handlers)) == before
    capsys.readouterr()


@pytest.mark.parametrize("quiet, verbose, level", [(True, 0, logging.ERROR),
                                                    (False, 0, logging.WARNING),
                                                    (False, 1, logging.INFO),
                                                    (False, 3, logging.DEBUG)])
def test_levels(quiet, verbose, level):
    from grasp_planner.logs import level as level_of

    assert level_of(quiet, verbose) == level


def test_a_log_line_is_one_line(capsys):
    from grasp_planner.logs import configure, reset

    configure(verbose=1)
    try:
        logging.getLogger("grasp_planner.test").warning("two\nlines \x1b[31m")
    finally:
        reset()
    assert capsys.readouterr().err == ("plan-grasp: warning: grasp_planner.test: two lines "
                                       "\\x1b[31m\n")
