"""The documentation speaks of the project only, and every document it points to exists.

* ``docs/`` and ``ambicap/`` must not tell who did the work or when: no "engineer", "integrator",
  "this round", and no "session" in the sense of a work session. "session" is the user's word in
  the modules about the user's data (a Pose2Sim session folder, a calibration session), listed in
  ``SESSION_IS_DATA``; an identifier such as ``session_trials`` is not the word.
* Every ``docs/...md`` path named in ``ambicap/``, ``benchmarks/`` or the README exists, and every
  relative link between the decisions documents (``docs/decisions/``) resolves.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEXT_SUFFIXES = {".py", ".md", ".txt", ".rst", ".toml"}
#: Words that narrate the work rather than describe the project (case-insensitive, whole words).
FORBIDDEN = re.compile(r"\b(engineers?|integrators?|this round|sessions?)\b", re.IGNORECASE)
#: Modules where "session" is the user's data: Pose2Sim's session folders, a rendered calibration session.
SESSION_IS_DATA = {"ambicap/io/pose2sim.py", "ambicap/io/scene.py", "ambicap/synth/board.py"}
#: Decisions documents linked before they are written (by another change); a link to any other missing
#: file fails.
PENDING_DECISIONS = {"removed.md"}
DOC_PATH = re.compile(r"docs/[\w./-]*?\.md")
MD_LINK = re.compile(r"\]\(([^)#\s]+\.md)(?:#[^)]*)?\)")


def _text_files(*folders: str) -> list[Path]:
    files = []
    for folder in folders:
        files += [p for p in sorted((ROOT / folder).rglob("*")) if p.is_file() and p.suffix in TEXT_SUFFIXES]
    return files


def _narration(path: Path) -> list[str]:
    """The lines of ``path`` that use a forbidden word, as ``"file:line: text"``."""
    rel = path.relative_to(ROOT).as_posix()
    found = []
    for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        for match in FORBIDDEN.finditer(line):
            if match.group(1).lower().startswith("session") and rel in SESSION_IS_DATA:
                continue
            found.append(f"{rel}:{number}: {line.strip()}")
    return found


def test_the_forbidden_words_are_found():
    # The check itself: each word is caught, in any case, and an identifier or the data modules are not.
    assert FORBIDDEN.search("as engineer X measured")
    assert FORBIDDEN.search("merged by the Integrator")
    assert FORBIDDEN.search("left for This round")
    assert FORBIDDEN.search("in the last session")
    assert not FORBIDDEN.search("session_trials(path) and render_session(out)")
    assert not FORBIDDEN.search("the background and the ground truth")


@pytest.mark.parametrize("folder", ["docs", "ambicap"])
def test_no_narration_of_the_work(folder):
    lines = [line for path in _text_files(folder) for line in _narration(path)]
    assert not lines, "words that narrate the work (say what the project does):\n" + "\n".join(lines)


def test_every_named_document_exists():
    sources = _text_files("ambicap", "benchmarks") + [ROOT / "README.md"]
    missing = []
    for path in sources:
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for doc in DOC_PATH.findall(line):
                if not (ROOT / doc).is_file():
                    missing.append(f"{path.relative_to(ROOT).as_posix()}:{number}: {doc}")
    assert not missing, "documents named but missing:\n" + "\n".join(missing)


def test_decisions_links_resolve_and_the_index_lists_every_topic():
    folder = ROOT / "docs" / "decisions"
    topics = sorted(p.name for p in folder.glob("*.md") if p.name != "README.md")
    assert topics, "docs/decisions/ holds no topic file"
    broken = []
    for path in sorted(folder.glob("*.md")):
        for target in MD_LINK.findall(path.read_text(encoding="utf-8")):
            if target in PENDING_DECISIONS and not (folder / target).exists():
                continue
            if not (path.parent / target).is_file():
                broken.append(f"{path.name}: {target}")
    assert not broken, "broken links in docs/decisions:\n" + "\n".join(broken)
    index = set(MD_LINK.findall((folder / "README.md").read_text(encoding="utf-8")))
    assert set(topics) <= index, f"topics missing from docs/decisions/README.md: {sorted(set(topics) - index)}"
