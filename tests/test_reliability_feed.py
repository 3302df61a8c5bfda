"""Campaign 6 in make test: the TCP feed under a stalled client, garbage, churn (1 s instead
of the campaign's minute) and running out of file descriptors."""

from __future__ import annotations

import random

import pytest

from theodolite.dev.reliability import campaign_tcp_feed as feed

pytestmark = pytest.mark.host


@pytest.mark.parametrize("name", feed.SCENARIOS)
def test_the_feed_copes(name):
    rng = random.Random(1)
    problem = {
        "loopback": feed.loopback,
        "never-reading": lambda: feed.never_reading(rng),
        "garbage": lambda: feed.garbage(rng),
        "churn": lambda: feed.churn(1.0),
        "out-of-fds": feed.out_of_fds,  # the accept thread died of EMFILE before
    }[name]()
    assert problem == ""
