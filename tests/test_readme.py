"""The README's Python examples run as written."""

import re
from pathlib import Path


def test_readme_examples_run():
    text = (Path(__file__).parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    agent = namespace["agent"]
    assert agent.num_envs == 4
    # the vector loop ran past Pendulum's 200-step limit, so every env was reset and decided afresh
    first_of_episode = [d for d in agent.decision_stats if d["step"] == 0]
    assert len(first_of_episode) == 8


def test_readme_falcon_commands_parse():
    """Every `falcon ...` command line in the README's shell blocks names real commands and options."""
    import shlex

    from cli_helpers import runner

    from falcon_cli.main import app

    root = Path(__file__).parents[1]
    text = "\n".join(p.read_text() for p in [root / "README.md", *sorted((root / "docs").glob("*.md"))])
    lines = [
        line.split(" #")[0]
        for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S)
        for line in block.replace("bash scripts/setup.sh && ", "").splitlines()
        if line.startswith(".venv/bin/falcon ")
    ]
    assert len(lines) >= 15
    for line in lines:
        args = shlex.split(line)[1:]
        result = runner.invoke(app, [*args, "--help"])
        assert result.exit_code == 0, f"{line}\n{result.output}"


def test_nothing_a_user_clones_points_outside_the_repository():
    """Docstrings, docs and the README cite `docs/algorithm.md` and `docs/envs.md`, never files a clone lacks."""
    root = Path(__file__).parents[1]
    files = [
        p
        for p in [*root.glob("*.md"), *root.glob("docs/*.md"), *root.glob("checkpoints/README.md")]
        + [p for d in ("wrappers", "envs", "falcon_cli", "checkpoints", "scripts") for p in (root / d).rglob("*.py")]
    ]
    bad = [
        f"{p.relative_to(root)}: {word}"
        for p in files
        for word in ("../shared", "shared/", "FALCON_SPEC", "ENV_FACTS")
        if word in p.read_text()
    ]
    assert len(files) > 50 and not bad, bad
    assert (root / "docs" / "algorithm.md").exists() and (root / "docs" / "envs.md").exists()
