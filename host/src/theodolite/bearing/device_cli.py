"""`theodolite bearing info|read|watch|upload|download|emit|export-eeprom`: talk to a Mona board.

Every command that talks to a board takes --port (a device such as /dev/ttyACM0, a pty from
`theodolite sim board`, or any pyserial URL), checks the protocol version first, and refuses
a firmware built from a different protocol definition.
"""

from __future__ import annotations

import argparse

from theodolite.bearing import eeprom_image
from theodolite.bearing.client import EMIT_MODES, MonaClient, rate_to_sets
from theodolite.bearing.kernel import quantize
from theodolite.bearing.weights import load_weights, save_weights
from theodolite.errors import TheodoliteError
from theodolite.transport import DEFAULT_BAUD, NoReply, hexdump_trace

GROUP = "bearing"
DEFAULT_WATCH_HZ = 10.0


def _add_port(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--port",
        required=True,
        help="serial device, pty or pyserial URL (e.g. /dev/ttyACM0, /dev/pts/3)",
    )
    p.add_argument("--baud", type=int, default=DEFAULT_BAUD, help="default %(default)s")
    p.add_argument("--trace", action="store_true", help="hex-dump the serial traffic on stderr")


def _connect(args) -> MonaClient:
    client = MonaClient.open(args.port, baud=args.baud, trace=hexdump_trace if args.trace else None)
    try:
        client.handshake()
    except BaseException:
        client.close()
        raise
    return client


def _info(args) -> int:
    with _connect(args) as client:
        info = client.info()
    print(f"firmware        {info.firmware_version}")
    print(f"protocol        {info.protocol_version} (schema 0x{info.schema_hash:08X})")
    if info.weight_status == "DEFAULTS":
        print("weights         defaults (eta = lambda = 1): no valid EEPROM slot")
    else:
        slot = info.weight_status.split("_")[1]
        print(f"weights         EEPROM slot {slot}, sequence {info.weight_seq}")
    print(f"robot id        {info.robot_id}")
    print(f"window          {info.window}")
    print(f"emitters        {info.emit}")
    print(f"sampling        {info.samples} samples per channel, {info.set_us} us per set")
    return 0


def _bearing_line(b) -> str:
    if not b.valid:
        return "no neighbour"
    sat = f"  saturated 0x{b.saturated:02X}" if b.saturated else ""
    return (
        f"{b.deg:8.2f} deg  signal {b.signal:5d}  active {b.active}  centre IR{b.centre + 1}{sat}"
    )


def _read(args) -> int:
    with _connect(args) as client:
        s = client.read_raw(args.sets)
        b = client.get_bearing()
    print("IR1..IR8 " + " ".join(f"{v:5d}" for v in s))
    print("bearing  " + _bearing_line(b))
    return 0


def _watch(args) -> int:
    with _connect(args) as client:
        sets = rate_to_sets(args.rate, client.info().set_us)
        client.start_stream(sets)
        shown = 0
        try:
            for b in client.streamed():
                print(_bearing_line(b), flush=True)
                shown += 1
                if args.count and shown >= args.count:
                    break
        except NoReply as exc:
            raise TheodoliteError(f"the stream stopped: {exc}") from None
        finally:
            client.stop_stream()
    return 0


def _upload(args) -> int:
    weights, _ = load_weights(args.weights)
    with _connect(args) as client:
        slot, seq = client.set_weights(weights)
        back = client.get_weights()
    expected = quantize(weights)
    if back != expected:
        raise TheodoliteError(
            f"read-back differs from {args.weights} after the commit (slot {slot}, seq {seq}): "
            f"board has {back}, expected {expected}"
        )
    print(
        f"uploaded {args.weights} to EEPROM slot {slot.split('_')[1]}, sequence {seq} "
        f"(window {weights.window}, robot {weights.robot_id}); read back and verified"
    )
    return 0


def _download(args) -> int:
    with _connect(args) as client:
        info = client.info()
        weights = client.get_weights()
    device = {
        "port": args.port,
        "firmware": info.firmware_version,
        "weight_status": info.weight_status,
        "weight_seq": info.weight_seq,
    }
    save_weights(args.output, weights, device=device)
    print(f"wrote {args.output} from {info.weight_status.lower()} (sequence {info.weight_seq})")
    return 0


def _emit(args) -> int:
    with _connect(args) as client:
        client.emit(args.mode)
    print(f"emitters {args.mode}")
    return 0


def _export(args) -> int:
    weights, _ = load_weights(args.weights)
    fmt = eeprom_image.write_image(args.output, weights, args.slot, args.seq)
    print(
        f"wrote {args.output} ({fmt}): slot {args.slot}, sequence {args.seq}; flash with "
        f"avrdude -p atmega2560 -c wiring -P PORT -U eeprom:w:{args.output}:i"
        if fmt == "Intel HEX"
        else f"wrote {args.output} ({fmt}): slot {args.slot}, sequence {args.seq}; "
        f"boot it with theodolite sim board --eeprom {args.output}"
    )
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "info",
        help="firmware and protocol versions, weight slot, window, sampling",
        description="Print what the board reports about itself (INFO).",
    )
    _add_port(p)
    p.set_defaults(handler=_info)

    p = subparsers.add_parser(
        "read",
        help="ambient-corrected intensities IR1..IR8 and the current bearing",
        description="READ_RAW averaged over --sets measurement sets, then GET_BEARING.",
    )
    _add_port(p)
    p.add_argument("--sets", type=int, default=4, help="sets to average, 1..16 (%(default)s)")
    p.set_defaults(handler=_read)

    p = subparsers.add_parser(
        "watch",
        help="stream bearings until Ctrl-C",
        description="STREAM bearings at about --rate Hz and print one line each.",
    )
    _add_port(p)
    p.add_argument("--rate", type=float, default=DEFAULT_WATCH_HZ, help="Hz (%(default)s)")
    p.add_argument("--count", type=int, default=0, help="stop after N bearings (0: never)")
    p.set_defaults(handler=_watch)

    p = subparsers.add_parser(
        "upload",
        help="write a weights file to the board's EEPROM and verify it",
        description="Validate W.json (theodolite.bearing-weights/1), SET_WEIGHTS, read the "
        "weights back and compare; prints the EEPROM slot and sequence number.",
    )
    _add_port(p)
    p.add_argument("weights", help="weights file (theodolite.bearing-weights/1)")
    p.set_defaults(handler=_upload)

    p = subparsers.add_parser(
        "download",
        help="save the board's weights as a weights file",
        description="GET_WEIGHTS and write them as theodolite.bearing-weights/1.",
    )
    _add_port(p)
    p.add_argument("-o", "--output", required=True, help="weights file to write")
    p.set_defaults(handler=_download)

    p = subparsers.add_parser(
        "emit",
        help="own IR emitters off, on or modulated (to be someone's neighbour)",
        description="Switch the board's own emitters; neighbours see only 'modulated'.",
    )
    _add_port(p)
    p.add_argument("mode", choices=sorted(EMIT_MODES, key=EMIT_MODES.get))
    p.set_defaults(handler=_emit)

    p = subparsers.add_parser(
        "export-eeprom",
        help="turn a weights file into an EEPROM image (.eep Intel HEX or .bin raw)",
        description="Write the firmware's EEPROM weight record for W.json, as avrdude "
        "(.eep/.hex) or the virtual board (.bin) load it.",
    )
    p.add_argument("weights", help="weights file (theodolite.bearing-weights/1)")
    p.add_argument("-o", "--output", required=True, help="image file: .eep, .hex or .bin")
    p.add_argument("--slot", choices=("A", "B"), default="A", help="default %(default)s")
    p.add_argument("--seq", type=int, default=1, help="sequence number (%(default)s)")
    p.set_defaults(handler=_export)
