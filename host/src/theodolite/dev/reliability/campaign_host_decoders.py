"""The host decoders' properties at scale (decoder_properties, with Hypothesis).

make test runs each property on 200 derandomised examples; this runs each on EXAMPLES[scale]
examples drawn from the campaign's seed, so a run with another SEED explores other inputs.
A property that fails is reported with Hypothesis's shrunk falsifying example.
"""

from __future__ import annotations

from hypothesis import HealthCheck, settings
from hypothesis import seed as hypothesis_seed

from theodolite.dev.reliability import decoder_properties as props
from theodolite.dev.reliability.registry import CampaignResult, Case, Scale, campaign

EXAMPLES = {"full": 2_000, "small": 50, "one": 2_000}  # per property (about 3 min in all)


@campaign("host-decoders", number=3, title="host frame and message decoders as properties")
def run(seed: int, scale: Scale) -> CampaignResult:
    result = CampaignResult()
    for name in props.PROPERTIES:
        props.EXAMPLES_RUN[name] = 0
        check = settings(
            max_examples=EXAMPLES[scale],
            deadline=None,
            database=None,
            suppress_health_check=list(HealthCheck),
        )(hypothesis_seed(seed)(props.build(name)))
        try:
            check()
            problem = ""
        except Exception as exc:  # the property's assertion, with the falsifying example
            problem = " ".join(str(exc).split())[:300] or type(exc).__name__
        ran = props.EXAMPLES_RUN[name]
        result.cases += ran - 1  # each example is a case; record() counts the last one
        result.record(
            Case(seed, f"{name}: {ran:,} examples", problem or "held"), failed=bool(problem)
        )
        result.rows.append((name.replace("_", " ")[:60], f"{ran:,} examples"))
    return result
