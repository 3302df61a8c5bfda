"""The host decoders as properties (Hypothesis): the frame decoder against an independent
one, round trips, resynchronisation, message bodies, the CCPU reader (the properties are in
theodolite.dev.reliability.decoder_properties). Derandomised: make test runs the same
examples every time."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, settings

from theodolite.dev.reliability.decoder_properties import PROPERTIES, build

pytestmark = pytest.mark.host

EXAMPLES = 150


@pytest.mark.parametrize("name", PROPERTIES)
def test_decoder_property(name):
    settings(
        derandomize=True,
        max_examples=EXAMPLES,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow],
    )(build(name))()


def test_the_campaign_runs_every_property_and_reports_a_failing_one(monkeypatch):
    from hypothesis import strategies as st

    from theodolite.dev.reliability import campaign_host_decoders, decoder_properties

    def below_ten(x):
        assert x < 10

    monkeypatch.setitem(decoder_properties._PLAIN, "below_ten", (below_ten, (st.integers(),)))
    chosen = ("encoded_frames_decode_back_exactly", "below_ten")
    monkeypatch.setattr(decoder_properties, "PROPERTIES", chosen)
    result = campaign_host_decoders.run(1, "small")
    assert result.failures == 1 and "below_ten" in result.worst.input
    assert result.cases >= campaign_host_decoders.EXAMPLES["small"]  # every example a case
