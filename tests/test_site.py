"""The documentation site (mkdocs.yml, docs/) covers the code: every public module has an entry in the API reference,
every page is in the navigation, and the tables that are the code's (config keys, info keys, commands) are
generated from it when the site is built (docs/hooks.py), never copied. The strict build itself (links, anchors,
docstrings) runs in .ci/run: about 17 s of CPU here, too slow for the suite."""

import dataclasses
import importlib.util
import pkgutil
import re
from pathlib import Path

import pytest
import yaml

import ultra_spine_agents
import ultra_spine_env
from ultra_spine_env.config import fields_markdown, spec

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
REFERENCE = DOCS / "reference"
_spec = importlib.util.spec_from_file_location("docs_hooks", DOCS / "hooks.py")
hooks = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(hooks)

#: The config dataclasses whose keys the reference lists (nested ones are found through them).
CONFIGS = (
    "ultra_spine_env.env_config.EnvConfig",
    "ultra_spine_env.config.SpineConfig",
    "ultra_spine_env.actuation.ActuationLayout",
    "ultra_spine_agents.training.config.TrainConfig",
)


def public_modules() -> set[str]:
    """Every module of the two packages whose dotted name has no part starting with an underscore."""
    names = set()
    for pkg in (ultra_spine_env, ultra_spine_agents):
        names.add(pkg.__name__)
        for module in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            if not any(part.startswith("_") for part in module.name.split(".")):
                names.add(module.name)
    return names


def reference_entries() -> list[str]:
    return [e for page in sorted(REFERENCE.glob("*.md")) for e in re.findall(r"^::: ([\w.]+)$", page.read_text(), re.M)]


def test_every_public_module_has_an_entry_in_the_api_reference():
    entries = reference_entries()
    missing = sorted(public_modules() - set(entries))
    assert not missing, f"add `::: NAME` for {missing} to the page of its room in docs/reference/ (index.md lists them)"
    assert sorted(set(entries) - public_modules()) == [], "an entry names no public module (moved or renamed?)"
    assert len(entries) == len(set(entries)), "a module has two entries"


def test_every_page_is_in_the_navigation():
    def pages(nav):
        for item in nav:
            if isinstance(item, str):
                yield item
            else:
                for value in item.values():
                    yield from pages(value) if isinstance(value, list) else [value]

    nav = set(pages(yaml.safe_load((REPO / "mkdocs.yml").read_text())["nav"]))
    files = {str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md")}
    assert nav == files, (sorted(files - nav), sorted(nav - files))


def test_every_config_has_its_generated_table_and_no_copy():
    text = "\n".join(p.read_text() for p in REFERENCE.glob("*.md"))
    for dotted in CONFIGS:
        assert f"\n<!-- generate: fields {dotted} -->\n" in text, dotted
    assert "| `randomization.gear_ratio_error` |" not in text  # the tables are generated, not copied


@pytest.mark.parametrize("dotted", CONFIGS)
def test_a_config_table_has_every_key_of_the_config_and_its_nested_ones(dotted):
    cls = hooks._import(dotted)
    rows = {r.split(" | ")[0].strip("| `"): r for r in hooks.fields(dotted).splitlines()[2:]}

    def keys(cls, prefix=""):
        import typing

        for f in dataclasses.fields(cls):
            yield prefix + f.name
            for nested, suffix in ultra_spine_env.config._nested_dataclasses(typing.get_type_hints(cls)[f.name]):
                yield from keys(nested, f"{prefix}{f.name}{suffix}.")

    assert list(rows) == list(keys(cls))
    assert all(r.count(" | ") == 4 for r in rows.values())  # key, type, range or choices, default, meaning


def test_the_env_config_table_has_ranges_defaults_and_the_reward_terms_names():
    from ultra_spine_env.tasks.base import Task

    table = hooks.fields("ultra_spine_env.env_config.EnvConfig")
    terms = ", ".join(f"`{t}`" for t in sorted(Task.reward_terms))
    assert f"| `reward` | mapping | keys: {terms} | required |" in table
    assert "| `control_dt` | float | `(0.0, 1.0]` | required | control period [s] |" in table
    assert "| `randomization.gear_ratio_error` | float | `[0.0, 0.5]` | `0.0` |" in table
    assert "| `eyelet_friction` | float or null | `[0.0, 2.0]` | `null` |" in table
    assert "| `task` | str | `bend`, `bend_twist`, `track`, `track_twist` | required |" in table
    assert "| `track.preview` | list of float | `[0.0, 60.0]` | `[0.1, 0.2, 0.4]` |" in table
    layout = hooks.fields("ultra_spine_env.actuation.ActuationLayout")
    assert "| `spindles[].windings[].ratio` | float | `[-100.0, 100.0]` | required |" in layout
    train = hooks.fields("ultra_spine_agents.training.config.TrainConfig")
    assert "| `distill.teacher` | str |  | required |" in train and "| `policy_kwargs` | mapping | keys: " in train


@dataclasses.dataclass(frozen=True)
class _Inner:
    a: int = spec("an int", lo=0, hi=3, default=1)


@dataclasses.dataclass(frozen=True)
class _Outer:
    name: str = spec("a name", choices=("x", "y"))
    inner: _Inner = spec("one inner", default=_Inner())
    inners: tuple[_Inner, ...] = spec("inners", default=())
    weights: dict = spec("weights | by name", default={})
    scale: float | None = spec("a scale", lo=0.0, lo_open=True, hi=1.0, default=None)


def test_fields_markdown_walks_nested_dataclasses_and_lists_of_them():
    assert fields_markdown(_Outer, keys={"weights": ("b", "a")}).splitlines() == [
        "| key | type | range or choices | default | meaning |",
        "|---|---|---|---|---|",
        "| `name` | str | `x`, `y` | required | a name |",
        "| `inner` | _Inner |  | its fields' defaults | one inner |",
        "| `inner.a` | int | `[0, 3]` | `1` | an int |",
        "| `inners` | list of _Inner |  | `[]` | inners |",
        "| `inners[].a` | int | `[0, 3]` | `1` | an int |",
        "| `weights` | mapping | keys: `a`, `b` | `{}` | weights \\| by name |",
        "| `scale` | float or null | `(0.0, 1.0]` | `null` | a scale |",
    ]


def test_the_info_keys_and_reward_terms_are_generated():
    from ultra_spine_env.core import info_keys_markdown
    from ultra_spine_env.tasks.base import Task

    page = (DOCS / "environments.md").read_text()
    assert info_keys_markdown() in hooks.render(page) and info_keys_markdown() not in page
    terms = hooks.reward_terms()
    assert all(f"| `{name}` |" in terms for name in Task.reward_terms)


def test_the_cli_reference_has_every_subcommand_and_flag():
    from ultra_spine_agents.cli.main import SUBCOMMANDS, build_parser

    page = hooks.render((REFERENCE / "cli.md").read_text())
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert len(sub.choices) == len(SUBCOMMANDS)
    for name, p in sub.choices.items():
        section = page.split(f"\n## `ultra-spine {name}`\n")[1].split("\n## ")[0]
        for action in p._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert f"`{flag}" in section or f", {flag}" in section, (name, flag)


def test_an_unknown_generator_fails_the_build():
    with pytest.raises(ValueError, match="unknown generator 'nope'"):
        hooks.render("text\n<!-- generate: nope -->\n")
    assert hooks.render("<!-- not a marker -->") == "<!-- not a marker -->"


def test_placeholders_in_angle_brackets_are_text_not_html_tags():
    markdown = pytest.importorskip("markdown")
    md = markdown.Markdown(extensions=[hooks.placeholders()])
    assert md.convert("default: runs/<config>_s<seed>_<time>") == (
        "<p>default: runs/&lt;config&gt;_s&lt;seed&gt;_&lt;time&gt;</p>"
    )
    assert md.convert("`a <b>` and *c* <https://x.org>") == (
        '<p><code>a &lt;b&gt;</code> and <em>c</em> <a href="https://x.org">https://x.org</a></p>'
    )
