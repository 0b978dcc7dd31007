"""The README's Python examples run as written (the closed-loop one shortened to 0.2 s)."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_the_two_commands():
    text = README.read_text()
    assert '.venv/bin/pip install -U pip && .venv/bin/pip install . && .venv/bin/drake-grasp demo' in text
    test_command = 'python3 -m venv .venv && .venv/bin/pip install -U pip && .venv/bin/pip install ".[test]" && ' \
                   '.venv/bin/python -m pytest'
    assert test_command in text
    assert test_command in (README.parent / ".ci" / "run").read_text()  # CI runs exactly that


INSERT = "# into the block above, before scene.build():\n"  # a block that adds to the one before it


def test_readme_python_examples_run():
    blocks = _python_blocks()
    assert len(blocks) >= 2
    for k, block in enumerate(blocks):
        if block.startswith(INSERT):  # run the block above with this one added where it says
            above = blocks[k - 1]
            i = above.index("diagram = scene.build()")
            block = above[:i] + block[len(INSERT):].replace("start=0.5", "start=0.1") + above[i:]  # (pushes in 0.2 s)
        namespace = {}
        exec(compile(block.replace("AdvanceTo(2.0)", "AdvanceTo(0.2)"), str(README), "exec"), namespace)
        if "simulator" in namespace:  # the controller example: the sphere is still held
            scene = namespace["scene"]
            ctx = scene.plant.GetMyContextFromRoot(namespace["simulator"].get_context())
            p_WO = scene.plant.EvalBodyPoseInWorld(ctx, scene.object_body).translation()
            assert np.linalg.norm(p_WO) < 1e-3
        if "diag" in namespace:  # its status, as the comment says (tracked: 9 contacts)
            assert namespace["diag"].status == "ok" and len(namespace["diag"].contact_names) == 9


def _synopsis() -> dict:
    """{subcommand or "": set of options} from the README's command-line synopsis block."""
    text = README.read_text()
    section = text[text.index("## Command line"):]
    block = re.search(r"```\n(.*?)```", section, flags=re.S).group(1)
    entries, current = {}, None
    for line in block.splitlines():
        if line.startswith("drake-grasp"):
            words = line.split()
            current = "" if words[1].startswith("[") else words[1]
            entries.setdefault(current, set())
        entries[current] |= set(re.findall(r"--[a-z][a-z0-9-]*", line))
    return entries


def _help_options(argv) -> set:
    import contextlib
    import io

    from drake_grasp.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main([*argv, "--help"]) == 0
    return set(re.findall(r"--[a-z][a-z0-9-]*", buf.getvalue())) - {"--help"}


def test_readme_synopsis_matches_help():
    synopsis = _synopsis()
    assert set(synopsis) == {"", "demo", "analyze", "simulate", "compare-solvers", "evaluate"}
    for command, options in synopsis.items():
        assert options == _help_options([command] if command else []), command


def test_readme_layout_names_every_module_and_benchmark():
    """The Layout section lists every module of the package and every benchmark script."""
    root = README.parent
    text = README.read_text(encoding="utf-8")
    layout = text[text.index("## Layout"):]
    layout = layout[: layout.index("\n## ", 1)] if "\n## " in layout[1:] else layout
    named = set(re.findall(r"`([A-Za-z0-9_]+\.py)`", layout))
    named |= {f"{m}.py" for m in re.findall(r"`drake_grasp\.([A-Za-z0-9_]+)`", layout)}  # the deprecated shims
    files = {p.name for p in (root / "drake_grasp").glob("*.py")} - {"__init__.py", "__main__.py"}
    files |= {p.name for p in (root / "benchmarks").glob("*.py")}
    assert not files - named, f"not in the README's Layout table: {sorted(files - named)}"
