"""`hexwire frame`: decode and encode SPI frames by hand, for debugging on the Pi."""

from __future__ import annotations

import argparse
import json
import sys

from hexwire import schemas

from .codec import FrameError, decode
from .fields import FieldError, encode_message, explain, parity_verdict
from .table import MESSAGES, by_name


def parse_hex(tokens: list[str]) -> bytes:
    """'00 87 04' or '008704' or '0x00,0x87' -> bytes; a bad token raises ValueError naming it."""
    text = " ".join(tokens).replace(",", " ")
    out = bytearray()
    for tok in text.split():
        tok = tok[2:] if tok.lower().startswith("0x") else tok
        if len(tok) % 2 or not tok:
            raise ValueError(f"'{tok}' is not a whole number of hex bytes")
        try:
            out += bytes.fromhex(tok)
        except ValueError:
            raise ValueError(f"'{tok}' is not hex") from None
    return bytes(out)


def _parse_value(text: str):
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("null", "none"):
        return None
    try:
        return int(text, 0)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def cmd_decode(args) -> int:
    try:
        data = parse_hex(args.bytes)
    except ValueError as exc:
        print(f"hexwire frame decode: {exc}", file=sys.stderr)
        return 2
    hexs = " ".join(f"{b:02X}" for b in data)
    raw = next((r for r in _raw_bytes() if len(data) == 1 and r["value"] == data[0]), None)
    if raw is not None:
        print(json.dumps({"raw_byte": raw["name"], "bytes": hexs, "meaning": raw["doc"]}, indent=2))
        return 0
    try:
        frame = decode(data, v2_only=args.v2_only)
        report = explain(frame, data)
    except (FrameError, FieldError) as exc:
        code, detail = (exc.code, exc.detail) if isinstance(exc, FrameError) else ("bad_field", str(exc))
        print(json.dumps({"error": code, "detail": detail, "parity": parity_verdict(data), "bytes": hexs}, indent=2))
        print(f"hexwire frame decode: bad frame: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(report, indent=2, ensure_ascii=False))
    return 0


def _raw_bytes():
    return schemas.load("messages.json")["raw_bytes"]


def cmd_encode(args) -> int:
    values = {}
    for item in args.fields:
        if "=" not in item:
            print(f"hexwire frame encode: '{item}' is not FIELD=VALUE", file=sys.stderr)
            return 2
        k, v = item.split("=", 1)
        values[k] = v if args.message == "debug_string" and k == "text" else _parse_value(v)
    try:
        data = encode_message(args.message, values, garbage=by_name(args.message).direction == "master_to_slave",
                              v2=args.v2)
    except (KeyError, FieldError, ValueError) as exc:
        print(f"hexwire frame encode: {exc.args[0] if isinstance(exc, KeyError) else exc}", file=sys.stderr)
        return 1
    print(" ".join(f"{b:02X}" for b in data))
    return 0


def cmd_list(args) -> int:
    for m in MESSAGES:
        fields = ", ".join(f"{f.name}:{f.type}" + (f"[{f.unit}]" if f.unit else "") for f in m.fields)
        print(f"0x{m.id:02X}  {m.name:<18} {m.direction:<16} {'multi' if m.multi else 'single':<6} {fields}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("frame", help="decode and encode SPI frames",
        description="The SPI frame codec of schemas/messages.json on the command line: decode hex bytes (either form), encode a message, list the table.")
    fs = p.add_subparsers(dest="frame_command", required=True, metavar="ACTION")
    d = fs.add_parser("decode", help="print a frame given as hex bytes as JSON; exit 1 if it is bad",
                      description="Decodes one frame, in 2016 or v2 form (told apart by the v2 start byte 0xE5).")
    d.add_argument("bytes", nargs="+", help="hex bytes, e.g. 00 87 04 FF 7F 81 01")
    d.add_argument("--v2-only", action="store_true", help="refuse a 2016-form frame, as a unit locked in v2 form does")
    d.set_defaults(run=cmd_decode)
    e = fs.add_parser("encode", help="print the bytes of a message as hex (garbage byte first for master frames)",
        description="Encodes a message of the table from FIELD=VALUE pairs and prints its bytes as hex, the garbage byte first for a master frame; --v2 in v2 form.")
    e.add_argument("message", choices=[m.name for m in MESSAGES], metavar="MESSAGE",
                   help="one of: " + ", ".join(m.name for m in MESSAGES))
    e.add_argument("fields", nargs="*", help="FIELD=VALUE, e.g. x=1 y=0 rotation=0 auto=1")
    e.add_argument("--v2", action="store_true", help="in v2 form: start byte, the frame, CRC-16")
    e.set_defaults(run=cmd_encode)
    ls = fs.add_parser("list", help="list the message table",
        description="Prints the message table of schemas/messages.json: IDs, names, directions, lengths and fields.")
    ls.set_defaults(run=cmd_list)
