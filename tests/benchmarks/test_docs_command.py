"""``python -m benchmarks.docs``: one command lists, and runs, every command behind ``docs/``."""

from pathlib import Path

from benchmarks import docs

ROOT = Path(__file__).resolve().parents[2]


def test_every_committed_result_has_its_command(capsys):
    docs.main(["--list"])
    listed = capsys.readouterr().out.splitlines()
    assert len(listed) == len(docs.DOCS)
    for command, line in zip(docs.DOCS, listed):
        assert line.startswith(command.command)
        if command.stdout:  # its standard output is committed, and so is what it wrote
            assert (ROOT / "docs" / f"{command.name}-stdout.md").is_file(), command.name
    outputs = {Path(arg) for c in docs.DOCS for arg in c.args if arg.startswith("docs/")}
    targets = {str(o.parent if o.suffix else o) for o in outputs}  # a file's folder, or the folder
    committed = {f"docs/{p.name}" for p in (ROOT / "docs").iterdir() if p.is_dir()}
    assert targets == committed  # every committed folder of results is some command's output


def test_the_readme_names_each_command_it_shows():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for command in docs.DOCS:
        assert f"python -m {command.module}" in readme, command.module
    assert "python -m benchmarks.docs" in readme
