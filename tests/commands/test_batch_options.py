"""Batch jobs get their options from the command's own parser, under the names the CLI's
checks use, so a job refuses the same outputs and reads under the same --strict rule."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import pytest

from terrainctl.batch.plan import COMMANDS, Job
from terrainctl.commands.base import INPUT_PARAMS, OUTPUT_PARAMS

CHECKED = set(INPUT_PARAMS) | set(OUTPUT_PARAMS) | {"strict"}


@pytest.mark.parametrize("command", COMMANDS)
def test_option_fields_carry_every_checked_parameter(command):
    from terrainctl.cli.batch import OPTION_BUILDERS, _command_of, with_options
    assert set(OPTION_BUILDERS) == set(COMMANDS)
    params = {p.name for p in _command_of(command).params}
    extra = ("--model", "mcr") if command in ("fit",) else \
        ("--classifier", "m.json") if command == "classify" else ()
    job = Job(key="k", inputs=("a.csv",), command=command, args=extra,
              output="o/k.report.html" if command == "report" else None)
    (planned,) = with_options([job], command)
    assert planned.refused is None, planned.refused
    names = {f.name for f in fields(planned.options)}
    assert params & CHECKED <= names
    assert planned.options.logs == (Path("a.csv"),)


def test_a_command_line_that_does_not_parse_fails_that_job_alone():
    from terrainctl.cli.batch import with_options
    jobs = [Job(key=k, inputs=(f"{k}.csv",), command="fit", args=("--model", "mcr", "--window", w))
            for k, w in (("good", "12"), ("bad", "x"))]
    good, bad = with_options(jobs, "fit")
    assert good.refused is None and good.options.window == 12
    assert bad.options is None and bad.refused[0] == 2 and "--window" in bad.refused[1]


def test_log_placeholder_reaches_the_options():
    from terrainctl.cli.batch import with_options
    job = Job(key="site__log07", inputs=("a.csv",), command="fit",
              args=("--model", "mcr", "--plot", "plots/{log}"))
    (planned,) = with_options([job], "fit")
    assert planned.options.plot == Path("plots/site__log07")
