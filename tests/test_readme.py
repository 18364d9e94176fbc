"""The README's loader example runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def _python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_opens_with_two_commands():
    text = README.read_text()
    first = re.search(r"```bash\n(.*?)```", text, flags=re.S).group(1).strip().splitlines()
    assert len(first) == 2
    assert "pip install -e ." in first[0] and "mgg run quick" in first[0]
    assert "pytest" in first[1]


#: a real run in the quick run's folder for the examples: two of its grippers on its cube, a
#: few candidates (the examples read runs/quick/label/franka/cube_5cm.h5)
EXAMPLE_RUN = {"run": {"grippers": ["franka", "fetch"], "objects": "builtin",
                       "object_ids": ["cube_5cm"]},
               "planner": {"num_candidates": 6, "chains": 64},
               "transfer": {"per_pair": 3}, "executor": {"jobs": 1}}


def test_readme_python_examples_run(tmp_path, monkeypatch):
    import mgg
    from mgg.config import config_from_dict

    monkeypatch.chdir(tmp_path)
    assert mgg.run(config_from_dict(EXAMPLE_RUN), "runs/quick", jobs=1).failed == 0
    blocks = _python_blocks()
    assert len(blocks) >= 3
    for code in blocks:
        exec(compile(code, str(README), "exec"), {})
    assert (tmp_path / "runs" / "small" / "transfer" / "fetch" / "cube_5cm.h5").is_file()


def test_readme_api_examples_use_only_the_public_api():
    """The loading and API sections import nothing but mgg (no deep imports)."""
    text = README.read_text()
    section = text[text.index("## Loading shards in training code"):text.index("<!-- run:start -->")]
    code = "\n".join(re.findall(r"```python\n(.*?)```", section, flags=re.S))
    imports = re.findall(r"^\s*(?:import|from)\s+(\S+)", code, flags=re.M)
    assert imports and set(imports) == {"mgg"}
    import mgg

    used = set(re.findall(r"\bmgg\.(\w+)", code))
    assert used <= set(dir(mgg)), used - set(dir(mgg))
