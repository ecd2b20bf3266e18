"""The README and docs/ pages: every relative link and image resolves, and every `neon ...`
command they show exists (its --help exits 0)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [
    ROOT / "README.md",
    ROOT / "CHANGELOG.md",
    *sorted((ROOT / "docs").glob("*.md")),
    ROOT / "benchmarks" / "README.md",
]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _anchors(page: Path) -> set[str]:
    heads = re.findall(r"^#+ (.+)$", page.read_text(), flags=re.M)
    return {re.sub(r"[^a-z0-9 -]", "", h.lower()).replace(" ", "-") for h in heads}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_and_images_resolve(page):
    for target in LINK.findall(page.read_text()):
        if re.match(r"[a-z]+://", target) or target.startswith("mailto:"):
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        assert dest.exists(), f"{page.name}: link {target!r} points at nothing"
        if anchor and dest.suffix == ".md":
            assert anchor in _anchors(dest), f"{page.name}: no heading #{anchor} in {dest.name}"


def _neon_commands() -> set[tuple[str, ...]]:
    """(`sim`, `record`), (`serve`,), ... for every `neon <sub> [<subsub>]` shown in a code span or block."""
    out = set()
    for page in PAGES:
        for line in page.read_text().splitlines():
            # a command line starts a code line, a code span, or follows a "$ " prompt
            for m in re.finditer(r"(?:^\s*|`|\$ )neon ((?:[a-z][a-z-]*)(?: [a-z][a-z-]*)?)", line):
                out.add(tuple(m.group(1).split()))
    return out


def _help_exit_code(words: tuple[str, ...]) -> int:
    """`neon <words> --help` in this process (a fresh `neon` process spends ~17 s importing
    LeRobot here; the console script is the same `main`, checked once by subprocess below)."""
    from lerobot_policy_neon.cli import main

    try:
        return main([*words, "--help"]) or 0
    except SystemExit as done:
        return done.code or 0


def test_every_neon_command_shown_exists(capsys):
    commands = _neon_commands()
    assert ("sim", "record") in commands and ("serve",) in commands
    for words in sorted(commands):
        # "neon serve --policy.path" is `serve`; "neon sim record" is both words
        if not any(_help_exit_code(words[:n]) == 0 for n in (len(words), 1)):
            raise AssertionError(f"`neon {' '.join(words)} --help` fails: {capsys.readouterr().err[-500:]}")
    assert _help_exit_code(("no-such-command",)) != 0  # the check can fail
    exe = Path(sys.executable).with_name("neon")
    proc = subprocess.run([str(exe), "serve", "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "--policy.path" in proc.stdout


def test_neon_refuses_flags_it_does_not_know_and_takes_lerobots_spelling(tmp_path, monkeypatch):
    import lerobot_policy_neon.evaluation.open_loop as open_loop
    from lerobot_policy_neon.cli import main

    with pytest.raises(SystemExit) as e:
        main(
            [
                "sim",
                "record",
                "--suite",
                "g1_goal",
                "--episodes",
                "1",
                "--out",
                str(tmp_path / "x"),
                "--bogus=1",
            ]
        )
    assert e.value.code == 2 and not (tmp_path / "x").exists()
    seen = {}

    def parsed_only(policy, repo, root, episodes, horizon, out):  # the evaluation itself is tested elsewhere
        seen["out"] = out
        return {"overall": {}, "per_group": {}}

    monkeypatch.setattr(open_loop, "open_loop_eval", parsed_only)
    main(["eval", "open-loop", "--policy.path=p", "--dataset.repo_id=r", f"--output_dir={tmp_path}"])
    assert seen["out"] == str(tmp_path)


def _leaf_commands(parser, path=()):
    """(words, subparser) for every `neon` subcommand that takes no further subcommand."""
    import argparse

    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
        return
    for name, child in subs[0].choices.items():
        yield from _leaf_commands(child, (*path, name))


def test_every_subcommand_refuses_a_flag_it_does_not_know(capsys):
    from lerobot_policy_neon.cli import FORWARDS_REST, build_parser, main

    leaves = list(_leaf_commands(build_parser()))
    assert len(leaves) > 10
    for words, sub in leaves:
        if words[0] in FORWARDS_REST:  # the rest goes to a LeRobot parser, which checks it itself
            continue
        required = [a for a in sub._actions if a.required]
        value = {a.dest: next(iter(a.choices)) if a.choices else "1" for a in required}
        args = [
            f"{a.option_strings[-1]}={value[a.dest]}" if a.option_strings else value[a.dest] for a in required
        ]
        with pytest.raises(SystemExit) as e:
            main([*words, *args, "--bogus-flag=1"])
        err = capsys.readouterr().err
        assert e.value.code == 2 and "--bogus-flag" in err, (words, err)


def test_readme_is_a_front_door_not_a_manual():
    """Five minutes' reading (about 12 kB); the detail belongs in docs/."""
    size = len((ROOT / "README.md").read_bytes())
    assert size <= 12_500, f"README.md is {size} bytes; move detail to docs/"
