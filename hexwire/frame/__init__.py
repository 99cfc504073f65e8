"""The SPI frame codec (Python twin of firmware/common/), driven by schemas/messages.json."""

from .codec import (
                    START,
                    Decoder,
                    Frame,
                    FrameError,
                    decode,
                    encode_frame,
                    header_parity_ok,
                    parse_exact,
                    payload_parity_ok,
                    to_v2,
                    type_byte,
)
from .crc import crc16
from .fields import FieldError, decode_fields, encode_message, explain
from .table import MESSAGES, PROTOCOL, RAW_BYTES, V2, MessageDef, by_id, by_name

__all__ = [
    "START", "V2", "RAW_BYTES", "crc16", "to_v2", "Decoder", "Frame", "FrameError", "decode", "encode_frame", "header_parity_ok", "payload_parity_ok",
    "parse_exact", "type_byte", "FieldError", "decode_fields", "encode_message", "explain", "MESSAGES", "PROTOCOL",
    "MessageDef", "by_id", "by_name",
]
