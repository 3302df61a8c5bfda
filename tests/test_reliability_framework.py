"""The reliability framework: registry, results, the runner's tables and its last line."""

from __future__ import annotations

import re

import pytest

from theodolite.dev.reliability import CampaignResult, Case, campaign, campaigns, registry
from theodolite.dev.reliability.__main__ import main

pytestmark = pytest.mark.host

LAST_LINE = re.compile(
    r"^reliability: cases=\d+ failures=\d+ fuzz_frames=\d+ power_cuts=\d+ torn=\d+ "
    r"link_bad_fixes=\d+ hdl_faults=\d+/\d+ host_cases=\d+ tracebacks=\d+$"
)


@pytest.fixture
def toy():
    """A registered toy campaign whose case with seed 13 fails."""

    def run(seed, scale):
        result = CampaignResult()
        for s in result.case_seeds(seed, scale, full=50, small=20):
            result.record(Case(s, f"bytes {s:02x}", f"score {s % 7}"), failed=s == 13, score=s % 7)
        result.figures["fuzz_frames"] = result.cases * 3
        result.figures["hdl_faults"] = (result.cases - result.failures, result.cases)
        return result

    campaign("toy", number=99, title="a toy")(run)
    yield run
    registry._REGISTRY.pop("toy")


def test_case_seeds_make_each_case_replayable_alone():
    assert list(CampaignResult.case_seeds(40, "small", full=9, small=3)) == [40, 41, 42]
    assert list(CampaignResult.case_seeds(41, "one", full=9, small=3)) == [41]
    assert len(CampaignResult.case_seeds(0, "full", full=9, small=3)) == 9


def test_the_worst_case_is_the_highest_scoring_failure_else_the_closest_call():
    r = CampaignResult()
    r.record(Case(1, "a"), failed=False, score=5)
    assert r.worst == Case(1, "a") and r.failures == 0
    r.record(Case(2, "b"), failed=True, score=0)
    r.record(Case(3, "c"), failed=False, score=9)
    assert r.worst == Case(2, "b") and r.failures == 1 and r.cases == 3


def test_merge_adds_counts_and_figures_and_keeps_the_worst():
    a, b = CampaignResult(), CampaignResult()
    a.record(Case(1, "a"), failed=False, score=1)
    a.figures.update(power_cuts=3, hdl_faults=(1, 2))
    b.record(Case(2, "b"), failed=True)
    b.figures.update(power_cuts=4, hdl_faults=(2, 2))
    a.distinct["points"] = {1, 2}
    b.distinct["points"] = {2, 3}
    a.merge(b)
    assert (a.cases, a.failures, a.worst, a.failed) == (2, 1, Case(2, "b"), [Case(2, "b")])
    assert a.figures == {"power_cuts": 7, "hdl_faults": (3, 4)}
    assert a.distinct == {"points": {1, 2, 3}}


def test_registering_two_functions_under_one_name_is_refused(toy):
    with pytest.raises(ValueError, match="twice"):
        campaign("toy", number=99, title="again")(lambda seed, scale: CampaignResult())


def test_the_package_registers_its_campaign_modules_in_the_issues_order():
    found = campaigns()
    assert [c.number for c in found] == sorted(c.number for c in found)
    assert {"fuzz-firmware", "power-cuts"} <= {c.name for c in found}


def test_runner_prints_a_table_with_the_replay_line_and_the_last_line(toy, capsys):
    assert main(["--campaign", "toy", "--seed", "5", "--scale", "small"]) == 1  # seed 13 fails
    out = capsys.readouterr().out.strip().splitlines()
    assert out[0] == "campaign 99 toy: a toy"
    text = "\n".join(out)
    assert "cases run" in text and "worst failure" in text and "seed 13: score 6" in text
    assert "make reliability CAMPAIGN=toy SEED=13 SCALE=one" in text
    assert LAST_LINE.match(out[-1]), out[-1]
    assert out[-1] == (
        "reliability: cases=20 failures=1 fuzz_frames=60 power_cuts=0 torn=0 link_bad_fixes=0 "
        "hdl_faults=19/20 host_cases=0 tracebacks=0"
    )


def test_replaying_the_reported_seed_runs_that_case_alone(toy, capsys):
    assert main(["--campaign", "toy", "--seed", "13", "--scale", "one"]) == 1
    assert (
        capsys.readouterr()
        .out.strip()
        .splitlines()[-1]
        .startswith("reliability: cases=1 failures=1 ")
    )
    assert main(["--campaign", "toy", "--seed", "14", "--scale", "one"]) == 0


def test_a_campaign_that_raises_counts_as_a_failure_and_the_others_still_run(capsys):
    def broken(seed, scale):
        raise RuntimeError("campaign bug")

    campaign("broken", number=98, title="raises")(broken)
    try:
        assert main(["--campaign", "broken", "--scale", "small"]) == 1
    finally:
        registry._REGISTRY.pop("broken")
    captured = capsys.readouterr()
    assert "raised RuntimeError('campaign bug')" in captured.out
    assert captured.out.strip().splitlines()[-1].startswith("reliability: cases=1 failures=1 ")


def test_an_unknown_campaign_is_a_one_line_usage_error(toy, capsys):
    assert main(["--campaign", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: no campaign nope: choose from ")
