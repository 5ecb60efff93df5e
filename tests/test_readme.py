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

    text = (Path(__file__).parents[1] / "README.md").read_text()
    lines = [
        line.split(" #")[0]
        for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S)
        for line in block.splitlines()
        if line.startswith(".venv/bin/falcon ")
    ]
    assert len(lines) >= 15
    for line in lines:
        args = shlex.split(line)[1:]
        result = runner.invoke(app, [*args, "--help"])
        assert result.exit_code == 0, f"{line}\n{result.output}"
