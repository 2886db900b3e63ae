"""The strict config reader against PyYAML's own safe loader (the reference for plain files)
and against the hostile inputs of issue 12."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import BadInput
from core.yamlsafe import MAX_DEPTH, YamlError, parse_yaml, read_yaml

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("path", sorted((REPO / "configs").rglob("*.yaml")),
                         ids=lambda p: str(p.relative_to(REPO)))
def test_that_every_shipped_config_reads_as_pyyaml_reads_it(path):
    data, lines = read_yaml(path)
    assert data == yaml.safe_load(path.read_text())
    assert lines[()] >= 1


def test_that_lines_name_where_each_value_stands():
    _, lines = parse_yaml("a: 1\nlegs:\n  - to: [1, 2]\n  - to: [3, 4]\n")
    assert lines[("a",)] == 1
    assert lines[("legs", 0, "to")] == 3
    assert lines[("legs", 1, "to")] == 4


NESTED_ALIASES = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, "
    f"*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}]\n"
    for i in range(9))


@pytest.mark.parametrize("text, why", [
    (NESTED_ALIASES, "anchor &a is not allowed"),
    ("a: 1\nb: *a\n", "alias *a is not allowed"),
    ("a: 1\nb: 2\na: 3\n", "duplicate key 'a'"),
    ("a: " + "[" * (MAX_DEPTH + 5) + "]" * (MAX_DEPTH + 5), "nested deeper than"),
    ("a: .nan\n", "non-finite number"),
    ("a: -.inf\n", "non-finite number"),
    ("a: " + "9" * 5000 + "\n", "beyond 64 bits"),
    ("a: [1,\n", "invalid YAML"),
])
def test_that_hostile_yaml_is_refused_in_one_line(text, why):
    with pytest.raises(YamlError) as info:
        parse_yaml(text, "m.yaml")
    message = str(info.value)
    assert why in message and message.startswith("m.yaml")
    assert "\n" not in message
    assert isinstance(info.value, BadInput)


def test_that_non_utf8_bytes_name_their_line(tmp_path):
    p = tmp_path / "v.yaml"
    p.write_bytes(b"a: 1\nb: caf\xe9\n")
    with pytest.raises(YamlError, match=r"v.yaml:2: not UTF-8"):
        read_yaml(p)


def test_that_missing_and_directory_paths_are_bad_input(tmp_path):
    with pytest.raises(YamlError, match="no such file"):
        read_yaml(tmp_path / "nope.yaml")
    with pytest.raises(YamlError, match="is a directory"):
        read_yaml(tmp_path)


def test_that_nonfinite_numbers_pass_when_asked_for():
    data, _ = parse_yaml("a: .inf\n", allow_nonfinite=True)
    assert data == {"a": float("inf")}


@settings(max_examples=400, deadline=2000)
@given(st.text(alphabet=st.sampled_from(list("ab:-[]{}&*!,.|>'\"#\n\t 019e+") + ["\u00e9"]),
               max_size=120))
def test_that_any_text_reads_or_is_refused_never_raises_otherwise(text):
    try:
        parse_yaml(text, "h.yaml")
    except YamlError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=200, deadline=2000)
@given(st.binary(max_size=200))
def test_that_any_bytes_read_or_are_refused(raw):
    try:
        parse_yaml(raw, "b.yaml")
    except YamlError as exc:
        assert "\n" not in str(exc)


def test_that_a_document_parsed_again_reads_as_a_fresh_parse_and_is_its_own_copy():
    from core import yamlsafe

    text = "a: 1\nb:\n  - x: [1.5, 2]\n  - y: {z: true}\nc: .inf\n"
    yamlsafe._PARSED.clear()
    first, lines = yamlsafe.parse_yaml(text, "one.yaml", allow_nonfinite=True)
    first["b"][0]["x"].append(99)  # the caller's copy, not the cache's
    lines[("a",)] = 42
    again, lines_again = yamlsafe.parse_yaml(text, "two.yaml", allow_nonfinite=True)
    yamlsafe._PARSED.clear()
    fresh, lines_fresh = yamlsafe.parse_yaml(text, "three.yaml", allow_nonfinite=True)
    assert again == fresh == yaml.safe_load(text) and lines_again == lines_fresh
    with pytest.raises(YamlError, match="two.yaml"):  # not allowed here: refused, naming it
        yamlsafe.parse_yaml(text, "two.yaml")
