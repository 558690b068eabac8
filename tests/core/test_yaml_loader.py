from __future__ import annotations

import math
import re
import time
from pathlib import Path

import pytest

from manipipe.core.errors import InputError, SourceLocation, SpecError
from manipipe.core.yaml_loader import (
    MAX_DEPTH,
    MAX_NODES,
    MAX_SPEC_BYTES,
    LoadedYaml,
    format_path,
    load_yaml_file,
    load_yaml_text,
    parse_override,
    set_by_path,
    split_path,
)

LINE = re.compile(r"^[^\n]+:\d+:\d+: (?:[\w.<>-]+: )?[^\n]+$")
NOT_ALLOWED = (
    "is not allowed (specs may only contain plain mappings, lists, strings, numbers, booleans and null)"
)


def errors(text: str | bytes, file: str = "s.yaml") -> list[str]:
    """Load ``text`` expecting a SpecError; return its lines, checking each is one well-formed line."""
    with pytest.raises(SpecError) as info:
        load_yaml_text(text, file=file)
    lines = [str(problem) for problem in info.value.problems]
    assert lines, "a SpecError must carry at least one problem"
    assert str(info.value) == "\n".join(lines)
    for line in lines:
        assert LINE.match(line), line
    return lines


def only_error(text: str | bytes, file: str = "s.yaml") -> str:
    lines = errors(text, file)
    assert len(lines) == 1, lines
    return lines[0]


def override_error(text: str, index: int = 1) -> str:
    with pytest.raises(SpecError) as info:
        parse_override(text, index=index)
    assert len(info.value.problems) == 1
    line = str(info.value)
    assert "\n" not in line
    assert "expected the form dotted.key=value" in line
    assert repr(text) in line
    return line


# -- plain loading and locations ----------------------------------------------------------------------


SPEC = """\
# a comment
name: demo
policy:
  kind: tabular
  params:
    lr: 0.5
    gamma: 0.9
train:
  transitions: [1, 2, 3]
  flags:
    - true
    - null
"""


def test_loads_plain_data() -> None:
    loaded = load_yaml_text(SPEC, file="spec.yaml")
    assert isinstance(loaded, LoadedYaml)
    assert loaded.file == "spec.yaml"
    assert loaded.data == {
        "name": "demo",
        "policy": {"kind": "tabular", "params": {"lr": 0.5, "gamma": 0.9}},
        "train": {"transitions": [1, 2, 3], "flags": [True, None]},
    }


def test_value_and_key_locations() -> None:
    loaded = load_yaml_text(SPEC, file="spec.yaml")
    assert loaded.value_locations[()] == SourceLocation("spec.yaml", 2, 1)
    assert loaded.value_locations[("name",)] == SourceLocation("spec.yaml", 2, 7)
    assert loaded.key_locations[("name",)] == SourceLocation("spec.yaml", 2, 1)
    assert loaded.value_locations[("policy", "params", "lr")] == SourceLocation("spec.yaml", 6, 9)
    assert loaded.key_locations[("policy", "params", "lr")] == SourceLocation("spec.yaml", 6, 5)
    assert loaded.value_locations[("train", "transitions", 2)] == SourceLocation("spec.yaml", 9, 23)
    assert loaded.value_locations[("train", "flags", 1)] == SourceLocation("spec.yaml", 12, 7)
    assert ("train", "flags", 1) not in loaded.key_locations


def test_locate_exact_prefix_and_key() -> None:
    loaded = load_yaml_text(SPEC, file="spec.yaml")
    assert loaded.locate(("policy", "params", "lr")) == SourceLocation("spec.yaml", 6, 9)
    assert loaded.locate(("policy", "params", "lr"), prefer_key=True) == SourceLocation("spec.yaml", 6, 5)
    # A missing field points at its parent mapping.
    assert loaded.locate(("policy", "params", "missing")) == loaded.value_locations[("policy", "params")]
    # With no key for the missing path, prefer_key also falls back to the parent's value.
    assert loaded.locate(("policy", "params", "missing"), prefer_key=True) == loaded.locate(
        ("policy", "params")
    )
    assert loaded.locate(("policy", "params"), prefer_key=True) == SourceLocation("spec.yaml", 5, 3)
    assert loaded.locate(("nope", "deeper")) == loaded.value_locations[()]
    # prefer_key on a list item (no key) falls back to the value.
    assert loaded.locate(("train", "flags", 0), prefer_key=True) == SourceLocation("spec.yaml", 11, 7)


def test_format_path() -> None:
    assert format_path(()) == ""
    assert format_path(("train", "transitions", 1)) == "train.transitions[1]"
    assert format_path(("ablate", "axes", 2, "values", 1, "params")) == "ablate.axes[2].values[1].params"
    assert format_path((0, "a")) == "[0].a"


def test_split_path_reads_both_forms() -> None:
    assert split_path("ablate.axes[2].values[1]") == ("ablate", "axes", 2, "values", 1)
    assert split_path("ablate.axes.2.values.1") == ("ablate", "axes", 2, "values", 1)
    assert split_path("m[0][1].k") == ("m", 0, 1, "k")
    assert split_path("a..b") is None and split_path("a[x]") is None and split_path("[0]") is None


def test_overrides_take_bracketed_indices() -> None:
    path, value, _ = parse_override("ablate.axes[1].values=[a]", index=1)
    assert path == ("ablate", "axes", 1, "values") and value == ["a"]


def test_numbers_including_nan_inf_and_exponent_floats() -> None:
    data = load_yaml_text(
        "a: 3e-4\nb: 1e5\nc: -2.5E+3\nd: .nan\ne: -.inf\nf: 1_000\ng: 0x1F\nh: '3e-4'\ni: 1.0e-3\n"
    ).data
    assert data["a"] == pytest.approx(3e-4) and isinstance(data["a"], float)
    assert data["b"] == 1e5 and isinstance(data["b"], float)
    assert data["c"] == -2500.0
    assert math.isnan(data["d"])
    assert data["e"] == -math.inf
    assert data["f"] == 1000
    assert data["g"] == 31
    assert data["h"] == "3e-4"
    assert data["i"] == pytest.approx(1e-3)


def test_timestamps_stay_strings_and_explicit_standard_tags_work() -> None:
    data = load_yaml_text(
        "d: 2024-01-31\nt: !!timestamp 2024-01-31T10:00:00Z\ns: !!str 12\n"
        "i: !!int '7'\nf: !!float '2'\nb: !!bool 'true'\nn: !!null ''\nl: !!seq [1]\nm: !!map {a: 1}\n"
    ).data
    assert data == {
        "d": "2024-01-31",
        "t": "2024-01-31T10:00:00Z",
        "s": "12",
        "i": 7,
        "f": 2.0,
        "b": True,
        "n": None,
        "l": [1],
        "m": {"a": 1},
    }


def test_plain_scalars_that_pyyaml_tags_specially_are_strings() -> None:
    assert load_yaml_text("op: =\nm: <<\n").data == {"op": "=", "m": "<<"}


def test_root_may_be_any_value() -> None:
    assert load_yaml_text("[1, 2]").data == [1, 2]
    assert load_yaml_text("hello").data == "hello"


# -- reading files and bytes ----------------------------------------------------------------------------


def test_load_yaml_file(tmp_path: Path) -> None:
    path = tmp_path / "spec.yaml"
    path.write_text("a: 1\n", encoding="utf-8")
    loaded = load_yaml_file(path)
    assert loaded.data == {"a": 1}
    assert loaded.file == str(path)
    assert loaded.value_locations[("a",)] == SourceLocation(str(path), 1, 4)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.yaml"
    with pytest.raises(SpecError) as info:
        load_yaml_file(path)
    assert str(info.value) == f"{path}:1:1: cannot read spec: No such file or directory"
    assert isinstance(info.value, InputError)


def test_directory_is_unreadable(tmp_path: Path) -> None:
    with pytest.raises(SpecError) as info:
        load_yaml_file(tmp_path)
    assert str(info.value).startswith(f"{tmp_path}:1:1: cannot read spec: ")
    assert "\n" not in str(info.value)


def test_bom_is_tolerated(tmp_path: Path) -> None:
    path = tmp_path / "bom.yaml"
    path.write_bytes(b"\xef\xbb\xbfa: 1\n")
    loaded = load_yaml_file(path)
    assert loaded.data == {"a": 1}
    assert loaded.key_locations[("a",)] == SourceLocation(str(path), 1, 1)
    assert load_yaml_text("\ufeffb: 2").data == {"b": 2}


def test_non_utf8_reports_first_bad_byte() -> None:
    # "name: café " is 11 characters (12 bytes), so the bad byte is in column 12.
    line = only_error("a: 1\nname: caf\xc3\xa9 \xff\n".encode("latin-1"))
    assert line.startswith("s.yaml:2:12: the spec is not valid UTF-8: byte 0xff")


def test_non_utf8_column_counts_characters() -> None:
    # "é" is two bytes but one column; the bad byte is the 10th character of line 1.
    line = only_error("ab: café \x80".encode().replace(b"\xc2\x80", b"\x80"))
    assert line.startswith("s.yaml:1:10: the spec is not valid UTF-8: byte 0x80")


def test_utf16_gets_a_hint() -> None:
    line = only_error("a: 1\n".encode("utf-16"))
    assert line.startswith("s.yaml:1:1: the spec is not valid UTF-8")
    assert "UTF-16" in line


def test_size_cap(tmp_path: Path) -> None:
    big = "a: '" + "x" * MAX_SPEC_BYTES + "'\n"
    assert (
        only_error(big) == f"s.yaml:1:1: the spec is larger than the limit of {MAX_SPEC_BYTES} bytes (1 MiB)"
    )
    path = tmp_path / "big.yaml"
    path.write_text(big, encoding="utf-8")
    with pytest.raises(SpecError, match=r":1:1: the spec is larger than the limit"):
        load_yaml_file(path)


@pytest.mark.parametrize("text", ["", "   \n\n", "# only a comment\n", "---\n", "~\n", b""])
def test_empty_spec(text: str | bytes) -> None:
    assert only_error(text) == "s.yaml:1:1: the spec is empty"


def test_control_character_is_located() -> None:
    assert (
        only_error("a: 1\nb: x\x07y\n")
        == "s.yaml:2:5: character '\\x07' (U+0007) is not allowed in a YAML spec"
    )


# -- syntax errors ----------------------------------------------------------------------------------------


def test_syntax_error_is_one_line_at_problem_mark() -> None:
    assert only_error("a: 1\nb: c: d\n") == "s.yaml:2:5: invalid YAML: mapping values are not allowed here"


def test_syntax_error_with_context_is_condensed() -> None:
    line = only_error("a: [1, 2\nb: 3\n")
    assert line.startswith("s.yaml:2:2: invalid YAML: while parsing a flow sequence at line 1, column 4: ")


def test_tab_indentation() -> None:
    line = only_error("a:\n\tb: 1\n")
    assert line.startswith("s.yaml:2:1: invalid YAML: ")
    assert "'\\t'" in line


def test_multiple_documents() -> None:
    line = only_error("a: 1\n---\nb: 2\n")
    assert line.startswith("s.yaml:2:1: the spec must be a single YAML document")


def test_undefined_alias() -> None:
    assert only_error("a: 1\nb: *nope\n") == "s.yaml:2:4: invalid YAML: found undefined alias 'nope'"


# -- duplicate keys -----------------------------------------------------------------------------------


def test_duplicate_key_reported_at_second_occurrence() -> None:
    assert only_error("a: 1\nb: 2\na: 3\n") == "s.yaml:3:1: a: duplicate key 'a' (first defined on line 1)"


def test_nested_duplicates_are_all_reported() -> None:
    lines = errors("policy:\n  params:\n    lr: 1\n    lr: 2\ntrain: {x: 1, x: 2}\n")
    assert lines == [
        "s.yaml:4:5: policy.params.lr: duplicate key 'lr' (first defined on line 3)",
        "s.yaml:5:15: train.x: duplicate key 'x' (first defined on line 5)",
    ]


# -- tags -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "tag"),
    [
        ("run: !!python/object/apply:os.system ['echo hi']\n", "!!python/object/apply:os.system"),
        ("fn: !!python/name:os.system\n", "!!python/name:os.system"),
        ("obj: !!python/object:collections.OrderedDict {}\n", "!!python/object:collections.OrderedDict"),
        ("x: !custom value\n", "!custom"),
        ("x: !custom {a: 1}\n", "!custom"),
        ("x: !!binary aGVsbG8=\n", "!!binary"),
        ("x: !!set {a: null}\n", "!!set"),
        ("x: !!omap [{a: 1}]\n", "!!omap"),
    ],
)
def test_unsafe_and_custom_tags_are_refused(text: str, tag: str) -> None:
    field = text.split(":", 1)[0]
    assert only_error(text) == f"s.yaml:1:{len(field) + 3}: {field}: YAML tag '{tag}' {NOT_ALLOWED}"


def test_unsafe_tag_never_runs_code(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    text = f"x: !!python/object/apply:builtins.exec [\"open(r'{marker}', 'w').close()\"]\n"
    errors(text)
    assert not marker.exists()


def test_standard_tag_on_wrong_kind() -> None:
    assert only_error("a: !!str {b: 1}\n") == "s.yaml:1:4: a: YAML tag '!!str' cannot be used on a mapping"
    assert only_error("a: !!map x\n") == "s.yaml:1:4: a: YAML tag '!!map' cannot be used on a scalar"


def test_bad_explicitly_tagged_scalar() -> None:
    assert only_error("a: !!int abc\n").startswith("s.yaml:1:4: a: 'abc' is not a valid !!int value")
    assert only_error("a: !!bool maybe\n") == "s.yaml:1:4: a: 'maybe' is not a valid !!bool value"


# -- merge keys -----------------------------------------------------------------------------------------


MERGE = """\
base: &base
  lr: 0.1
  opt: {name: sgd}
extra: &extra
  lr: 0.2
  steps: 10
one:
  <<: *base
  lr: 0.5
two:
  <<: [*extra, *base]
"""


def test_merge_keys_are_supported() -> None:
    loaded = load_yaml_text(MERGE, file="m.yaml")
    assert loaded.data["one"] == {"lr": 0.5, "opt": {"name": "sgd"}}  # explicit keys win
    assert loaded.data["two"] == {"lr": 0.2, "steps": 10, "opt": {"name": "sgd"}}  # earlier source wins
    assert "<<" not in loaded.data["one"]
    # The explicit key is located where it is written; merged ones where the anchor wrote them.
    assert loaded.key_locations[("one", "lr")] == SourceLocation("m.yaml", 9, 3)
    assert loaded.key_locations[("one", "opt")] == SourceLocation("m.yaml", 3, 3)
    assert loaded.value_locations[("two", "steps")] == SourceLocation("m.yaml", 6, 10)


def test_nested_merges_and_quoted_merge_key() -> None:
    data = load_yaml_text("a: &a {x: 1}\nb: &b {<<: *a, y: 2}\nc: {<<: *b, z: 3}\nd: {'<<': 4}\n").data
    assert data["c"] == {"x": 1, "y": 2, "z": 3}
    assert data["d"] == {"<<": 4}


def test_merge_of_a_non_mapping() -> None:
    line = only_error("a: {<<: 3}\n")
    assert line.startswith("s.yaml:1:9: a.<<: merge key '<<' needs a mapping or a list of mappings")
    line = only_error("l: &l [1]\nb:\n  <<: *l\n")
    assert line.startswith("s.yaml:3:7: b.<<: merge key '<<' needs a mapping or a list of mappings")


def test_merge_key_twice_is_a_duplicate() -> None:
    line = only_error("a: &a {x: 1}\nb:\n  <<: *a\n  <<: *a\n")
    assert line == "s.yaml:4:3: b.<<: duplicate key '<<' (first defined on line 3)"


def test_recursive_merge() -> None:
    assert "recursive merge" in only_error("a: &a {<<: *a}\n")
    assert "recursive structure" in only_error("a: &a {b: {<<: *a}}\n")


# -- mapping keys must be strings ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1: x\n", 's.yaml:1:1: mapping key 1 is read as an integer; keys must be strings (quote it: "1")'),
        (
            "a:\n  1.5: x\n",
            's.yaml:2:3: a: mapping key 1.5 is read as a float; keys must be strings (quote it: "1.5")',
        ),
        (
            "null: x\n",
            's.yaml:1:1: mapping key null is read as null; keys must be strings (quote it: "null")',
        ),
        ("on: x\n", 's.yaml:1:1: mapping key on is read as a boolean; keys must be strings (quote it: "on")'),
        ("?\n: x\n", "s.yaml:1:2: mapping key is empty (read as null); keys must be strings"),
        ("[a]: b\n", "s.yaml:1:1: mapping keys must be strings, not a list"),
        ("? {a: 1}\n: b\n", "s.yaml:1:3: mapping keys must be strings, not a mapping"),
    ],
)
def test_non_string_keys(text: str, expected: str) -> None:
    assert only_error(text) == expected


def test_quoted_and_alias_keys_are_strings() -> None:
    assert load_yaml_text("'1': x\n\"null\": y\nk: &k name\n*k : v\n").data == {
        "1": "x",
        "null": "y",
        "k": "name",
        "name": "v",
    }


# -- aliases, bombs, recursion and depth ---------------------------------------------------------------


def billion_laughs(levels: int = 9) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for level in range(1, levels):
        items = ", ".join([f"*a{level - 1}"] * 9)
        lines.append(f"a{level}: &a{level} [{items}]")
    return "\n".join(lines) + "\n"


def test_aliases_expand_and_locate_at_the_alias() -> None:
    loaded = load_yaml_text("defaults: &d {lr: 1}\nuse: *d\n", file="a.yaml")
    assert loaded.data == {"defaults": {"lr": 1}, "use": {"lr": 1}}
    assert loaded.data["use"] is not loaded.data["defaults"]
    assert loaded.value_locations[("use",)] == SourceLocation("a.yaml", 2, 6)
    assert loaded.value_locations[("use", "lr")] == SourceLocation("a.yaml", 1, 19)


def test_billion_laughs_is_stopped_quickly() -> None:
    start = time.perf_counter()
    line = only_error(billion_laughs())
    elapsed = time.perf_counter() - start
    assert f"the spec expands to more than {MAX_NODES} values" in line
    assert "alias" in line
    assert elapsed < 10.0  # generous: it takes well under a second


def test_small_alias_expansion_is_fine() -> None:
    data = load_yaml_text(billion_laughs(levels=3)).data
    assert len(data["a2"]) == 9 and len(data["a2"][0]) == 9


def test_merge_fan_out_is_bounded() -> None:
    lines = ["a0: &a0 {k0: 1}"]
    for i in range(1, 120):
        sources = ", ".join(f"*a{j}" for j in range(i))
        lines.append(f"a{i}: &a{i} {{k{i}: 1, <<: [{sources}]}}")
    start = time.perf_counter()
    assert f"more than {MAX_NODES} values" in only_error("\n".join(lines))
    assert time.perf_counter() - start < 10.0


def test_recursive_alias() -> None:
    assert only_error("a: &a [1, *a]\n") == (
        "s.yaml:1:11: a[1]: recursive alias '*a': it refers to a list or mapping that contains it"
    )
    assert "recursive alias '*m'" in only_error("m: &m {self: *m}\n")


def test_deep_nesting_is_refused() -> None:
    ok = "a: " + "[" * (MAX_DEPTH - 1) + "]" * (MAX_DEPTH - 1) + "\n"
    load_yaml_text(ok)
    deep = "a: " + "[" * 5000 + "]" * 5000 + "\n"
    line = only_error(deep)
    assert line.endswith(f"nesting is deeper than {MAX_DEPTH} levels")


def test_deep_nesting_through_aliases_is_refused() -> None:
    lines = ["l0: &l0 " + "[" * 20 + "1" + "]" * 20]
    for i in range(1, 8):
        lines.append(f"l{i}: &l{i} " + "[" * 20 + f"*l{i - 1}" + "]" * 20)
    assert only_error("\n".join(lines)).endswith(f"nesting is deeper than {MAX_DEPTH} levels")


# -- overrides ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "path", "value", "column"),
    [
        ("policy.params.lr=3e-4", ("policy", "params", "lr"), 3e-4, 18),
        ("train.transitions=[1, 2]", ("train", "transitions"), [1, 2], 19),
        ("flag=true", ("flag",), True, 6),
        ("x=null", ("x",), None, 3),
        ("m={a: 1}", ("m",), {"a": 1}, 3),
        ("s='text'", ("s",), "text", 3),
        ("s=''", ("s",), "", 3),
        ("s=a=b", ("s",), "a=b", 3),
        ("envs.0.name-x=cube", ("envs", 0, "name-x"), "cube", 15),
        (" a.b = 2", ("a", "b"), 2, 8),
    ],
)
def test_parse_override(text: str, path: tuple[str | int, ...], value: object, column: int) -> None:
    got_path, got_value, location = parse_override(text, index=3)
    assert got_path == path
    assert got_value == value
    assert type(got_value) is type(value)
    assert location == SourceLocation("<override -o #3>", 1, column)


def test_override_without_equals() -> None:
    assert override_error("policy.lr", index=2) == (
        "<override -o #2>:1:1: override 'policy.lr': no '=' found; expected the form dotted.key=value"
    )


def test_override_empty_key() -> None:
    assert override_error("=1").startswith("<override -o #1>:1:1: override '=1': the key before '=' is empty")


def test_override_bad_segments() -> None:
    assert override_error("a..b=1").startswith(
        "<override -o #1>:1:3: a: override 'a..b=1': the key has an empty"
    )
    assert override_error("a.b$c=1").startswith(
        "<override -o #1>:1:3: a: override 'a.b$c=1': key segment 'b$c' may only contain"
    )
    assert override_error("a.=1").startswith("<override -o #1>:1:3: a: ")


def test_override_bad_value() -> None:
    line = override_error("a.b=[1,")
    assert line.startswith(
        "<override -o #1>:1:8: a.b: override 'a.b=[1,' has an invalid value: invalid YAML: "
    )
    line = override_error("a=!!python/name:os.system")
    assert line.startswith(
        "<override -o #1>:1:3: a: override 'a=!!python/name:os.system' has an invalid value"
    )
    assert NOT_ALLOWED in line
    line = override_error("a={x: 1, x: 2}")
    assert line.startswith(
        "<override -o #1>:1:10: a.x: override 'a={x: 1, x: 2}' has an invalid value: duplicate"
    )


def test_override_empty_value() -> None:
    assert "the value after '=' is empty" in override_error("a=")
    line = override_error("color=#ff0000")
    assert line.startswith("<override -o #1>:1:7: color: ")
    assert "'#' starts a YAML comment" in line


# -- set_by_path --------------------------------------------------------------------------------------------


def test_set_by_path_creates_mappings() -> None:
    data: dict[str, object] = {"policy": {"kind": "x"}, "empty": None}
    assert set_by_path(data, ("policy", "params", "lr"), 0.1) is None
    assert set_by_path(data, ("empty", "a"), 1) is None
    assert set_by_path(data, ("new", "deep", "key"), "v") is None
    assert data == {
        "policy": {"kind": "x", "params": {"lr": 0.1}},
        "empty": {"a": 1},
        "new": {"deep": {"key": "v"}},
    }


def test_set_by_path_lists() -> None:
    data: dict[str, object] = {"envs": [{"name": "a"}, {"name": "b"}]}
    assert set_by_path(data, ("envs", 1, "name"), "c") is None
    assert set_by_path(data, ("envs", 0), {"name": "z"}) is None
    assert data == {"envs": [{"name": "z"}, {"name": "c"}]}


@pytest.mark.parametrize(
    ("path", "message"),
    [
        (
            ("policy", "kind", "x"),
            "cannot set policy.kind.x: policy.kind is a string ('tabular'), not a mapping",
        ),
        (("lr", "x"), "cannot set lr.x: lr is a float (0.5), not a mapping or a list"),
        (("envs", 5), "cannot set envs[5]: index 5 is out of range for envs (a list of 1)"),
        (("envs", "name"), "cannot set envs.name: envs is a list, so 'name' must be an index instead"),
        ((), "the key is empty"),
    ],
)
def test_set_by_path_errors_leave_data_unchanged(path: tuple[str | int, ...], message: str) -> None:
    data: dict[str, object] = {"policy": {"kind": "tabular"}, "lr": 0.5, "envs": [1]}
    before = repr(data)
    result = set_by_path(data, path, 1)
    assert result is not None and result.startswith(message)
    assert repr(data) == before


def test_override_round_trip() -> None:
    loaded = load_yaml_text(SPEC)
    path, value, _ = parse_override("policy.params.lr=3e-4", index=1)
    assert set_by_path(loaded.data, path, value) is None
    assert loaded.data["policy"]["params"]["lr"] == pytest.approx(3e-4)
