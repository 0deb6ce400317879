"""The docs: the README is a user guide of at most 12 kB that describes what `python train.py` runs, links
docs/environments.md and its anchors, and its Python snippets run; no docs page is over 20 kB, and the docs cite
only files the repository has (the site's own links and anchors: `mkdocs build --strict` in .ci/run).
docs/environments.md cannot go stale: its info-keys table is the code's (generated when the site is built), every
key a step gives is in it, the vector env's options table names every keyword the vector env takes; the
observation's layout prints usefully."""

import importlib.util
import inspect
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ultra_spine_env
from ultra_spine_env.info import INFO_KEYS, info_keys_markdown
from ultra_spine_env.vector import UltraSpineVectorEnv

REPO = Path(__file__).resolve().parent.parent
DOCS = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]
README = (REPO / "README.md").read_text()
ENVIRONMENTS = (REPO / "docs" / "environments.md").read_text()
_spec = importlib.util.spec_from_file_location("docs_hooks", REPO / "docs" / "hooks.py")
hooks = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(hooks)
#: docs/environments.md as the site shows it: docs/hooks.py's generators run on its markers.
RENDERED = hooks.render(ENVIRONMENTS)

# --- the README and every page ----------------------------------------------------------------------------


def test_readme_is_at_most_12_kb():
    assert (REPO / "README.md").stat().st_size <= 12_000


@pytest.mark.parametrize("page", DOCS[1:], ids=lambda p: str(p.relative_to(REPO / "docs")))
def test_no_docs_page_is_over_20_kb(page):
    assert page.stat().st_size <= 20_000, f"{page.relative_to(REPO)}: split it (docs/results/ holds the studies)"


def test_the_readme_describes_the_config_python_train_py_runs():
    from ultra_spine_agents.training.config import DEFAULT_CONFIG, load_train_config

    intro = README.split("\n## ")[0]  # what a new user reads first
    cfg = load_train_config(DEFAULT_CONFIG)
    assert f"`configs/train/{DEFAULT_CONFIG.name}`" in intro
    assert f"{cfg.max_minutes:g}-minute time box" in intro
    assert f"{cfg.n_timesteps / 1e6:g} M steps" in intro
    assert f"runs/{DEFAULT_CONFIG.stem}_s0_<time>/evaluation.json" in intro


def _slug(heading: str) -> str:
    """A heading's anchor as GitHub and MkDocs' toc both make it (for the headings these docs have)."""
    return re.sub(r"[\s]+", "-", re.sub(r"[^\w\s-]", "", heading.strip().lower()))


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_linked_file_exists(doc):
    text = doc.read_text()
    for target in re.findall(r"\]\(([^)\s#]+)[)#]", text):  # Markdown links and images, anchors aside
        if "://" in target:
            continue
        assert (doc.parent / target).exists(), f"{doc.name} links {target}, which does not exist"


def test_the_readmes_anchors_exist():
    """The README is read on GitHub, outside the site's strict build: its links' anchors are checked here."""
    links = re.findall(r"\]\(([^)\s#]+\.md)#([^)\s]+)\)", README)
    assert links
    for target, anchor in links:
        headings = re.findall(r"^#+ (.+)$", (REPO / target).read_text(), flags=re.M)
        assert anchor in {_slug(h) for h in headings}, f"README links {target}#{anchor}: no such heading"


def test_no_file_cites_a_file_the_repository_lacks():
    sources = [
        *DOCS,
        *REPO.glob("ultra_spine_env/**/*.py"),
        *REPO.glob("ultra_spine_env/**/*.yaml"),
        *REPO.glob("agents/**/*.py"),
        *REPO.glob("configs/**/*.yaml"),
    ]
    for path in sources:
        text = path.read_text()
        assert "DESIGN.md" not in text, path
        for cited in re.findall(r"\bdocs/[\w./-]+\.(?:md|png)\b", text):
            assert (REPO / cited).exists(), f"{path.relative_to(REPO)} cites {cited}"


# --- docs/environments.md ---------------------------------------------------------------------------------


def _info_keys_section(text: str) -> str:
    return text.split("\n## Info keys\n")[1].split("\n## ")[0]


def _documented_keys() -> set[str]:
    return set(re.findall(r"^\| `([\w<>]+)` \|", _info_keys_section(RENDERED), flags=re.M))


def test_the_info_keys_table_is_the_codes():
    section = _info_keys_section(ENVIRONMENTS)
    assert section.count("\n<!-- generate: info_keys -->\n") == 1, "the section's table is generated, not copied"
    assert "| `tip_orientation_error` |" not in section  # no stale copy beside it
    assert info_keys_markdown() in _info_keys_section(RENDERED)


@pytest.mark.parametrize("env_id", list(ultra_spine_env.ENV_IDS))
def test_every_key_a_step_gives_is_documented(env_id):
    documented = _documented_keys()
    env = gym.make(env_id)
    _, reset_info = env.reset(seed=0)
    _, _, _, _, info = env.step(env.action_space.sample())
    env.close()
    for key in info:
        assert key in documented or (key.startswith("reward_") and "reward_<term>" in documented), key
    assert {k.name for k in INFO_KEYS} <= set(info)  # and every documented key is given


def test_the_vector_envs_options_are_all_documented():
    section = ENVIRONMENTS.split("## The vector env")[1].split("\n## ")[0]
    options = set(re.findall(r"^\| `(\w+)` \|", section, flags=re.M))
    keywords = {p for p in inspect.signature(UltraSpineVectorEnv.__init__).parameters if p not in ("self", "config")}
    keywords.discard("overrides")  # the env config's keys: the table's last row
    assert keywords <= options, keywords - options
    envs = gym.make_vec("UltraSpine/Bend-v3", num_envs=2, vectorization_mode="vector_entry_point", threads=1)
    assert envs.metadata["render_fps"] == 50 and "render_fps" in section
    envs.close()


def test_the_observation_structure_prints_its_entries_with_their_slices():
    env = gym.make("UltraSpine/Bend-v3", observe_last_action=True)
    s = env.unwrapped.observation_structure
    text = repr(s)
    env.close()
    assert text.splitlines()[0] == f"ObservationStructure({s.size} floats, {len(s.entries)} entries):"
    assert len(s) == s.size == env.observation_space.shape[0]
    for line, e in zip(text.splitlines()[1:], s.entries):
        sl = s[e.name]
        assert line.split()[:2] == [f"[{sl.start}:{sl.stop}]", e.name] and f"[{e.unit}]" in line


def test_the_readme_links_the_environments_doc_and_its_kwargs_are_the_tables():
    assert "docs/environments.md" in README
    assert 'randomization={"gear_ratio_error": 0.15}' in README  # the snippet passes the tables' protocol
    assert 'randomization={"gear_ratio_error": 0.15}' in ENVIRONMENTS and np.isclose(
        gym.make("UltraSpine/Bend-v3").unwrapped.config.randomization.gear_ratio_error, 0.0
    )  # the id's own default, which the doc says differs from the tables'


def test_the_readmes_python_snippets_run():
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert len(blocks) >= 2
    for block in blocks:
        namespace: dict = {}
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - the README's own code
        for value in namespace.values():
            if isinstance(value, (gym.Env, gym.vector.VectorEnv)):
                value.close()
