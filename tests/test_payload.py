"""hexwire.payload.parse at the edges of its limits: each refusal names its reason, every payload
inside the limits parses as json.loads does (the parser is built once per thread)."""

import json
import threading

import pytest

from hexwire.payload import INT_MAX, INT_MIN, MAX_DIGITS, PayloadError, parse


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
