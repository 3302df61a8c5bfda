"""`make reliability`: campaigns that throw bulk input, faults and power cuts at the system.

A campaign is a module `campaign_<name>.py` in this package that registers one function:

    from theodolite.dev.reliability import Case, CampaignResult, Scale, campaign

    @campaign("fuzz-firmware", number=1, title="protocol fuzzing of the firmware in simavr")
    def run(seed: int, scale: Scale) -> CampaignResult:
        result = CampaignResult()
        for case_seed in result.case_seeds(seed, scale, full=2000, small=20):
            ...                                   # one case from random.Random(case_seed)
            result.record(Case(case_seed, "what was sent"), failed=..., score=...)
        result.figures["fuzz_frames"] = frames    # fields of the last line (FIGURES)
        return result

The runner (`python -m theodolite.dev.reliability`, `make reliability`) imports every such
module, runs the campaigns in the issue's order, prints one table per campaign and the
machine-readable last line. docs/reliability.md has the campaigns and how to replay a case.
"""

from theodolite.dev.reliability.registry import (
    FIGURES,
    SCALES,
    Campaign,
    CampaignResult,
    Case,
    Scale,
    campaign,
    campaigns,
)

__all__ = [
    "FIGURES",
    "SCALES",
    "Campaign",
    "CampaignResult",
    "Case",
    "Scale",
    "campaign",
    "campaigns",
]
