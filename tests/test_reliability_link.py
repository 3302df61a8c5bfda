"""Campaign 3, host side, in make test: the recorded CCPU session corrupted at 1e-4..1e-2."""

from __future__ import annotations

import random

import pytest

from theodolite.dev.reliability import campaign_ccpu_link as link

pytestmark = pytest.mark.host


def test_corrupt_hits_about_the_rate_and_nothing_at_zero():
    data = bytes(range(256)) * 40
    assert link.corrupt(data, 0.0, random.Random(1)) == (data, set())
    _, hit = link.corrupt(data, 1e-2, random.Random(1))
    assert 50 < len(hit) < 160


def test_no_corrupted_frame_becomes_a_fix_and_intact_frames_decode():
    result = link.run(1, "small")
    assert result.cases == 6 and result.failures == 0, result.failed
    assert result.figures["link_bad_fixes"] == 0


def test_a_forged_frame_would_be_counted(monkeypatch):
    """The comparison can fail: a valid frame the clean stream does not hold (as corruption
    that passed the CRC would be) is counted as forged."""
    from theodolite.protocol import messages
    from theodolite.protocol.ccpu_spec import PROTOCOL
    from theodolite.protocol.slip import encode_frame

    layout = next(m for m in PROTOCOL.messages if m.name == "CAPTURE").to_host
    fields = {f.name: (1,) * f.count if f.count > 1 else 1 for f in layout.fields}
    forged = encode_frame(messages.encode(PROTOCOL, "CAPTURE", "to_host", 200, **fields))
    setup, chunks = link._session()
    clean = link.run_case(setup, chunks, 0.0, 1)
    assert clean["forged_frames"] == 0 and clean["decoded_intact"] == clean["intact"]
    monkeypatch.setattr(link, "corrupt", lambda data, rate, rng: (data + forged, set()))
    assert link.run_case(setup, chunks, 0.0, 1)["forged_frames"] == 1
