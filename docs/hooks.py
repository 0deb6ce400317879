"""The documentation site's build hook (mkdocs.yml `hooks:`): the tables that are the code's are generated
when the site is built, never copied into the pages.

A page asks for one with a marker line, replaced by the generator's Markdown:

    <!-- generate: info_keys -->                                  every key of a step's info
    <!-- generate: fields ultra_spine_env.env_config.EnvConfig -->  a config's fields (config.fields_markdown)
    <!-- generate: reward_terms -->                               the reward terms an env config can weight
    <!-- generate: hyperparameters -->                            a training config's hyperparams, per algo
    <!-- generate: cli -->                                        every `ultra-spine` subcommand and its flags

`render(markdown)` does the replacing (tests/test_site.py calls it too); an unknown generator or class fails
the build.

The docstrings and help texts write placeholders in angle brackets (`runs/<config>_s<seed>_<time>`, `vertebra_<i>`),
which Markdown would take for HTML tags and hide; `placeholders()`, added to every Markdown conversion (the pages'
and mkdocstrings'), shows them as text.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import re
import warnings
from collections.abc import Callable

MARKER = re.compile(r"^<!-- generate: (\w+)(?: ([\w.]+))? -->$", flags=re.M)


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _import(dotted: str) -> object:
    module, _, name = dotted.rpartition(".")
    return getattr(importlib.import_module(module), name)


def config_keys() -> dict[str, dict[str, object]]:
    """The allowed names of the configs' mapping fields, by config class and dotted key."""
    from ultra_spine_agents.training.config import POLICY_KWARGS
    from ultra_spine_env.tasks.base import Task

    return {
        "ultra_spine_env.env_config.EnvConfig": {"reward": Task.reward_terms},
        "ultra_spine_env.config.SpineConfig": {
            "spring_ratings": "keys: a cable's kind (`vertical`, `saddle`) or its name",
        },
        "ultra_spine_agents.training.config.TrainConfig": {
            "env_kwargs": "keys: the env config's ([EnvConfig](env-config.md))",
            "policy_kwargs": POLICY_KWARGS,
            "hyperparams": "keys: the algo's ([below](#hyperparameters))",
        },
    }


def fields(dotted: str | None) -> str:
    from ultra_spine_env.config import fields_markdown

    if not dotted:
        raise ValueError("generate: fields needs a config class, e.g. ultra_spine_env.env_config.EnvConfig")
    return fields_markdown(_import(dotted), keys=config_keys().get(dotted))


def info_keys(_: str | None = None) -> str:
    from ultra_spine_env.core import info_keys_markdown

    return info_keys_markdown()


def reward_terms(_: str | None = None) -> str:
    """The reward terms every task has (`Task.reward_terms`), each with its function's docstring."""
    from ultra_spine_env.tasks.base import Task

    lines = ["| term | what it pays (per step, times its weight) |", "|---|---|"]
    for name, fn in sorted(Task.reward_terms.items()):
        lines.append(f"| `{name}` | {_cell(inspect.getdoc(fn) or '')} |")
    return "\n".join(lines)


def hyperparameters(_: str | None = None) -> str:
    """Per algo, the names a training config's `hyperparams` may set, and the ranges checked before SB3 sees
    them (`ultra_spine_agents.algorithms`)."""
    from ultra_spine_agents.algorithms import ALGOS, HYPER_RANGES, hyperparameter_names
    from ultra_spine_env.errors import ConfigError

    lines = ["| algo | hyperparams |", "|---|---|"]
    for algo in ALGOS:
        try:
            with warnings.catch_warnings():  # importing SBX imports JAX libraries that warn of their own deprecations
                warnings.simplefilter("ignore", DeprecationWarning)
                names = ", ".join(f"`{n}`" for n in sorted(hyperparameter_names(algo)))
        except ConfigError as err:  # an SBX algo without the sbx extra
            names = f"(not installed where the site was built: {err})"
        lines.append(f"| `{algo}` | {_cell(names)} |")
    lines += ["", "| hyperparameter | range |", "|---|---|"]
    for name, (lo, hi, lo_open) in HYPER_RANGES.items():
        lines.append(f"| `{name}` | `{'(' if lo_open else '['}{lo}, {hi}]` |")
    return "\n".join(lines)


def _arguments(parser: argparse.ArgumentParser) -> list[str]:
    formatter = argparse.HelpFormatter(parser.prog, width=100)
    lines = ["| argument | default | meaning |", "|---|---|---|"]
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.option_strings:
            name = ", ".join(action.option_strings)
            if action.nargs != 0:
                name += " " + formatter._format_args(action, action.metavar or action.dest.upper())
        else:
            name = formatter._format_args(action, action.metavar or action.dest)
        default = action.default
        shown = "" if default in (None, False, [], argparse.SUPPRESS) or action.nargs == 0 else f"`{default}`"
        help_text = formatter._expand_help(action) if action.help else ""
        lines.append(f"| `{_cell(name)}` | {_cell(shown)} | {_cell(help_text)} |")
    return lines


def cli(_: str | None = None) -> str:
    """Every subcommand of `ultra-spine` (the registry of `ultra_spine_agents.cli.main`), its usage and flags."""
    from ultra_spine_agents.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    out = []
    for name, p in sub.choices.items():
        p.formatter_class = lambda prog: argparse.HelpFormatter(prog, width=100)
        out += [f"## `ultra-spine {name}`", ""]
        if helps.get(name):
            out += [helps[name], ""]
        if p.description and p.description != helps.get(name):
            out += [p.description, ""]
        out += ["```text", p.format_usage().strip().removeprefix("usage: "), "```", ""]
        out += [*_arguments(p), ""]
        if p.epilog:
            out += [p.epilog, ""]
    return "\n".join(out).rstrip()


GENERATORS: dict[str, Callable[[str | None], str]] = {
    "info_keys": info_keys,
    "fields": fields,
    "reward_terms": reward_terms,
    "hyperparameters": hyperparameters,
    "cli": cli,
}


def render(markdown: str) -> str:
    """`markdown` with every `<!-- generate: NAME [ARG] -->` line replaced by its generator's Markdown."""

    def generated(match: re.Match) -> str:
        name, arg = match.groups()
        if name not in GENERATORS:
            raise ValueError(f"unknown generator {name!r} in a page; known: {sorted(GENERATORS)}")
        return GENERATORS[name](arg)

    return MARKER.sub(generated, markdown)


def placeholders():
    """A Markdown extension: `<word>` and `</word>` outside code as text, not as HTML tags, with the whole token they
    stand in (`runs/<config>_s<seed>_<time>`, whose underscores are then no emphasis); it runs before Markdown's
    raw-HTML and emphasis patterns. (Markdown is imported here: the tests load this module without MkDocs.)"""
    from markdown import Extension
    from markdown.inlinepatterns import InlineProcessor
    from markdown.util import AtomicString

    class Placeholder(InlineProcessor):
        def handleMatch(self, m: re.Match, data: str) -> tuple[str, int, int]:  # noqa: N802 - Markdown's name
            return AtomicString(m.group(0)), m.start(0), m.end(0)

    class Placeholders(Extension):
        def extendMarkdown(self, md) -> None:  # noqa: N802 - Markdown's name
            token = r"[\w./-]*(?:</?[A-Za-z_][\w.-]*>[\w./-]*)+"
            md.inlinePatterns.register(Placeholder(token, md), "placeholder", 95)

    return Placeholders()


def on_config(config):
    """MkDocs' hook: every Markdown conversion, the pages' and mkdocstrings', gets `placeholders()`."""
    config.markdown_extensions.append(placeholders())
    return config


on_config.mkdocs_priority = 100  # mkdocs.plugins.event_priority: before mkdocstrings reads the extensions


def on_page_markdown(markdown: str, **_: object) -> str:
    """MkDocs' hook: a page's Markdown before it is rendered."""
    return render(markdown)
