"""Whatever a hand edit does to a profile, reading it gives a Profile or a ProfileError, never a crash."""

from __future__ import annotations

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pvitune.profiles import ProfileError, dump_profile, parse_profile

junk = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=6)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


def _read(text: str) -> None:
    try:
        p = parse_profile(text)
    except ProfileError as exc:
        assert exc.problems and all(isinstance(x.message, str) and x.message for x in exc.problems)
    else:
        assert parse_profile(dump_profile(p)) is not None  # anything accepted can be written and read back


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_value_anywhere(example_text, data):
    doc = yaml.safe_load(example_text)
    paths = [p for p in _paths(doc) if p]
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        parent = doc
        try:
            for step in path[:-1]:
                parent = parent[step]
            parent[path[-1]] = data.draw(junk)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier replacement removed this path
    _read(yaml.safe_dump(doc, sort_keys=False))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, 10**6), insert=st.text(max_size=4))
def test_any_cut_or_insertion_of_the_text(example_text, cut, insert):
    at = cut % (len(example_text) + 1)
    _read(example_text[:at])
    _read(example_text[:at] + insert + example_text[at:])
