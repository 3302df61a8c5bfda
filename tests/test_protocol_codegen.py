"""The generated headers and modules match protocol/*.toml and VERSION."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from theodolite.dev import codegen
from theodolite.protocol import schema

pytestmark = pytest.mark.host
REPO = Path(__file__).resolve().parents[1]


def test_generated_files_are_fresh():
    stale = [str(p.relative_to(REPO)) for p in codegen.stale_files(REPO)]
    assert stale == [], f"stale generated files {stale}: run make protocol and commit them"


def test_a_changed_definition_makes_the_outputs_stale(tmp_path):
    copy = tmp_path / "repo"
    shutil.copytree(REPO / "protocol", copy / "protocol")
    shutil.copy(REPO / "VERSION", copy / "VERSION")
    for path, text in codegen.outputs(REPO).items():
        target = copy / path.relative_to(REPO)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text)
    assert codegen.stale_files(copy) == []
    mona = copy / "protocol" / "mona.toml"
    mona.write_text(mona.read_text().replace('name = "schema_hash"', 'name = "schema_crc"'))
    stale = {p.name for p in codegen.stale_files(copy)}
    assert {"mona_protocol.h", "mona_spec.py"} <= stale


def test_schema_hash_changes_with_the_definition():
    framing, framing_raw = schema.load_framing(REPO / "protocol")
    import tomllib

    raw = tomllib.loads((REPO / "protocol" / "mona.toml").read_text())
    before = schema.schema_hash(framing_raw, raw)
    raw["message"][1]["id"] = 0x02
    assert schema.schema_hash(framing_raw, raw) != before


def test_version_is_stamped_everywhere():
    import theodolite

    version = (REPO / "VERSION").read_text().strip()
    assert theodolite.__version__ == version
    header = (REPO / "firmware-avr" / "src" / "version.h").read_text()
    major, minor, patch = version.split(".")
    assert f"FW_VERSION_MAJOR {major}u" in header and f"FW_VERSION_PATCH {patch}u" in header


def test_bad_definition_is_rejected_with_its_location(tmp_path):
    shutil.copytree(REPO / "protocol", tmp_path / "protocol")
    mona = tmp_path / "protocol" / "mona.toml"
    mona.write_text(mona.read_text().replace('type = "u32"', 'type = "u33"'))
    with pytest.raises(
        schema.SchemaError, match=r"mona.toml:PING.to_host.schema_hash: unknown type"
    ):
        schema.load_protocol(tmp_path / "protocol", "mona")


def test_the_verilog_header_gives_every_field_its_offset():
    framing, _ = schema.load_framing(REPO / "protocol")
    proto = schema.load_protocol(REPO / "protocol", "ccpu")
    header = codegen.render_protocol_verilog(proto, framing)
    for msg in proto.messages:
        for direction, prefix in (("to_host", "CCPU_"), ("to_device", "CCPU_CMD_")):
            layout = getattr(msg, direction)
            offset = 0
            for f in layout.fields if layout else ():
                name = f"{prefix}{msg.name}_{f.name.upper()}"
                size = schema.SCALAR_TYPES[f.base][2]
                assert (
                    f"localparam integer {name}_OFFSET = {offset}, {name}_SIZE = {size}, "
                    f"{name}_COUNT = {f.count};"
                ) in header
                offset += f.size
    assert "CCPU_CAPTURE_WIDTH_OFFSET = 26," in header  # 2 + 4 + 4 + 4 x 4: by hand once
