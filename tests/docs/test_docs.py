"""The documentation against the tree: docs/algorithms.md names files and the functions in them
(its `- Code:` and `- Tests:` lines), and every equation of the paper has its section there."""
import os
import re

from _paths import ROOT

ALGORITHMS = os.path.join(ROOT, "docs", "algorithms.md")


def _read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def _references(text):
    """(line number, path, [names]) for each `- Code:` / `- Tests:` line: the first backquoted
    token is a path of the checkout, the backquoted identifiers after it are names in that file
    (a later path on the line starts a new group)."""
    out = []
    for k, line in enumerate(text.splitlines(), 1):
        if not re.match(r"- (Code|Tests): `", line):
            continue
        path = None
        for tok in re.findall(r"`([^`]+)`", line):
            if "/" in tok:
                path = tok
                out.append((k, path, []))
            elif path and re.fullmatch(r"[A-Za-z_][A-Za-z_0-9]*", tok):
                out[-1][2].append(tok)
    return out


def test_algorithms_page_names_what_exists():
    refs = _references(_read(ALGORITHMS))
    assert len(refs) > 40
    missing = []
    for k, path, names in refs:
        full = os.path.join(ROOT, path)
        if not os.path.exists(full):
            missing.append(f"line {k}: {path} does not exist")
            continue
        if names:
            src = _read(full)
            missing += [f"line {k}: {path} has no {n}" for n in names
                        if not re.search(rf"\b{n}\b", src)]
    assert not missing, "docs/algorithms.md is out of date:\n" + "\n".join(missing)


def test_algorithms_page_has_a_section_per_equation():
    headings = [ln for ln in _read(ALGORITHMS).splitlines() if ln.startswith("## ")]
    for n in range(1, 11):
        assert any(f"eq. ({n})" in h for h in headings), f"no section for eq. ({n})"


def _module_map():
    """{directory: set of module names} from the README's module map (How it is built): a line
    `dir/  text` starts a directory, a line `  a, b, c  text` lists its modules."""
    text = _read(os.path.join(ROOT, "README.md"))
    block = text.split("## How it is built", 1)[1].split("```")[1]
    out, current = {}, None
    for line in block.splitlines():
        m = re.match(r"(\S+/)\s", line + " ")
        if m:
            current = out.setdefault(m.group(1).rstrip("/"), set())
            continue
        m = re.match(r"  ([A-Za-z_0-9]+(?:, [A-Za-z_0-9]+)*)(?:\s{2,}|\s*$)", line)
        if m and current is not None:
            current.update(m.group(1).split(", "))
    return out


def test_readme_module_map_matches_the_tree():
    listed = _module_map()
    for folder, ext in (("core/cylinderlight", ".py"), ("freecad_cylinderlight", ".py"),
                        ("core/clib", ".c")):
        have = {f[:-len(ext)] for f in os.listdir(os.path.join(ROOT, folder))
                if f.endswith(ext) and f != "__init__.py"}
        assert listed.get(folder) == have, (
            f"README.md's module map of {folder}/: missing {sorted(have - listed[folder])}, "
            f"not in the tree {sorted(listed[folder] - have)}")
    for folder in listed:
        assert os.path.isdir(os.path.join(ROOT, folder)), f"README.md names {folder}/"


def test_tests_keep_their_layout():
    """No test edits sys.path (conftest.py does, once), hard-codes a path of this machine, finds
    the checkout from its own place (tests/_paths.py does: a test may move between folders), or
    imports bench/ (the references the benchmarks share are tests/reference)."""
    tests = os.path.join(ROOT, "tests")
    bad = []
    for d, dirs, names in os.walk(tests):
        for n in names:
            path = os.path.join(d, n)
            # conftest and _paths set the paths; the GUI smoke test and the fuzz runner run as
            # scripts of their own, outside pytest
            if not n.endswith(".py") or n in ("conftest.py", "_paths.py", "gui_smoke.py") or \
                    path in (os.path.abspath(__file__), os.path.join(tests, "fuzz", "run.py")):
                continue
            for k, line in enumerate(_read(path).splitlines(), 1):
                if re.search(r"sys\.path\.|/usr/lib/freecad|/work/|^\s*(import _bench|from bench\b"
                             r"|import bench\b)|dirname\(os\.path\.abspath\(__file__", line):
                    bad.append(f"{os.path.relpath(path, ROOT)}:{k}: {line.strip()}")
    assert not bad, "\n".join(bad)
