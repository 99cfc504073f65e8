"""hexwire.payload.parse at the edges of its limits: each refusal names its reason, every payload
inside the limits parses as json.loads does (the parser is built once per thread), and its fast
path gives what its full path gives."""

import contextlib
import json
import threading

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexwire import payload
from hexwire.payload import INT_MAX, INT_MIN, MAX_DIGITS, PayloadError, parse


@contextlib.contextmanager
def full_path_only():
    """parse taking its full path only (its fast path always unsure)."""
    saved = payload._parse_fast
    payload._parse_fast = lambda text: payload._UNSURE
    try:
        yield
    finally:
        payload._parse_fast = saved


@pytest.mark.parametrize("text", [
    '{"a": 1, "b": [1.5, -2, {"c": null, "d": "é"}], "e": true}', str(INT_MAX), str(INT_MIN), "9" * 18,
    "-" + "9" * 18, '"\\u2028"', "[]", "1e308", "-0.0", '{"a": {"a": {"a": 1}}}',
])
def test_what_is_inside_the_limits_parses_as_json_loads_does(text):
    assert parse(text.encode()) == json.loads(text)


@pytest.mark.parametrize("text, reason", [
    (str(INT_MAX + 1), "out_of_range"), (str(INT_MIN - 1), "out_of_range"),
    ("1" * (MAX_DIGITS + 1), "number_too_long"), ("1e400", "non_finite"), ("NaN", "non_finite"),
    ('{"a": 1, "a": 1}', "duplicate_field"), ('[{"b": {"x": 1, "y": 2, "x": 3}}]', "duplicate_field"),
    ("\ufeff{}", "not_json"), ("{", "not_json"), ('{"a": 1} x', "not_json"),
])
def test_what_is_outside_them_is_refused_with_its_reason(text, reason):
    with pytest.raises(PayloadError) as exc:
        parse(text.encode())
    assert exc.value.reason == reason


def test_threads_parse_at_once_without_mixing_their_values():
    docs = [json.dumps({"i": i, "v": [i * 0.5, str(i)], "k": {"n": -i}}) for i in range(200)]
    bad = []

    def work(offset):
        for _ in range(20):
            for i, d in enumerate(docs[offset:] + docs[:offset]):
                if parse(d) != json.loads(d):
                    bad.append(d)

    threads = [threading.Thread(target=work, args=(k * 50,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not bad


def _typed(value):
    """A value with the type of every number and boolean spelled out (1, 1.0 and True are == in Python)."""
    if isinstance(value, dict):
        return {k: _typed(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_typed(v) for v in value]
    return (type(value).__name__, repr(value))


def _outcome(text: bytes):
    try:
        return ("value", _typed(parse(text)))
    except PayloadError as exc:
        return ("refused", exc.reason, exc.detail)


_json_values = st.recursive(
    st.none() | st.booleans() | st.text(max_size=5)
    | st.integers(min_value=-(10**21), max_value=10**21) | st.sampled_from([INT_MAX, INT_MIN, INT_MAX + 1, INT_MIN - 1])
    | st.floats(allow_nan=True, allow_infinity=True),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner, max_size=4),
    max_leaves=12)
_spellings = st.sampled_from(["", " ", "\n", '{"a": 1, "a": 2}', "1e400", "-1E999", "1e-400", "NaN", "Infinity",
                              "9" * 19, "-" + "9" * 19, "1" * 25, "0" * 3, "-0", "01", ",", "]", "}", "\ufeff", "\x00",
                              '"a":', '"\\":"', '"\\ud800"', "18446744073709551616", "-9223372036854775809",
                              "1.0000000000000000000001", "1e0000000000000000000001"])


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(value=_json_values, before=_spellings, after=_spellings, at=st.integers(min_value=0, max_value=40),
       insert=_spellings, compact=st.booleans())
def test_the_fast_path_gives_what_the_full_path_gives(value, before, after, at, insert, compact):
    """payload.parse tries the C scanner with numbers checked after it (_parse_fast) before the full
    path: on generated JSON, spelled out (NaN, 1e400, huge integers, whitespace), cut and spliced,
    it returns the same value with the same types, or the same refusal with the same words."""
    text = json.dumps(value, separators=(",", ":") if compact else None)
    for variant in (text, before + text + after, text[:at] + insert + text[at:]):
        data = variant.encode("utf-8", "surrogatepass")
        fast = _outcome(data)
        with full_path_only():
            full = _outcome(data)
        assert fast == full, variant


def test_a_message_takes_the_fast_path():
    text = '{"ir_bl":0.3,"ir_br":null,"lidar":1.11,"seq":7,"stamp_ns":1767225600000000000,"v":[1,-2.5e3,{"a":true}]}'
    assert payload._parse_fast(text.encode()) == json.loads(text)
    assert payload._parse_fast(b" " + text.encode()) is payload._UNSURE  # whitespace: the full path decides
    assert payload._parse_fast(b'{"a":1,"a":2}') is payload._UNSURE  # a duplicate, which orjson would pass
    assert payload._parse_fast(b'{"a":12345678901234567890123}') is payload._UNSURE  # orjson: a float
