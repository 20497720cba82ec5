"""The README's promises: its Python example runs, its key table is `teleobs keys`."""

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_python_example_runs(tmp_path):
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "run.npz").exists()


def test_key_table_matches_teleobs_keys(capsys):
    from teleobs.cli import main

    main(["keys", "--markdown"])
    table = capsys.readouterr().out
    text = README.read_text()
    begin, end = text.index("<!-- keys:begin -->\n"), text.index("<!-- keys:end -->")
    assert text[begin + len("<!-- keys:begin -->\n"):end] == table


def test_readme_names_the_two_commands():
    text = README.read_text()
    assert 'pip install -e ".[test]" && teleobs reproduce --out runs/paper' in text
    assert "python -m pytest" in text
    assert "python -m pytest" in (README.parent / ".ci" / "run").read_text()
