"""The documentation names only what exists: every repository path (`sim/fmcw.py`, `docs/imaging.md`), every
project name (`millipcd.imaging.range.range_fft`) in backticks, and every relative link of the README,
docs/*.md, CHANGELOG.md and the model card, and every path and project name in a docstring of the packages."""

import ast
import importlib
import inspect
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("millipcd", "sim", "scenes", "hardware")
# top-level entries of the checkout, less what runs write (out/, runs/ are git-ignored outputs)
TOP = {p.name for p in ROOT.iterdir() if not p.name.startswith(".") or p.name == ".ci"} - {"out", "runs", "build"}
FILE_SUFFIXES = {"h5", "ply", "json", "png", "npz", "pt", "md", "py", "cfg", "bin", "txt", "html", "csv", "mat"}
DOCS = sorted([ROOT / "README.md", ROOT / "CHANGELOG.md", ROOT / "millipcd" / "weights" / "MODEL_CARD.md",
               *(ROOT / "docs").glob("*.md")])
BACKTICKED = re.compile(r"``([^`]+?)``|`([^`]+)`")
FENCED = re.compile(r"^```.*?^```", re.S | re.M)
LINK = re.compile(r"\]\(([^)\s#]+)(?:#[^)]*)?\)")
DOTTED = re.compile(r"^((?:%s)(?:\.[A-Za-z_]\w*)+)" % "|".join(PACKAGES))
PATH = re.compile(r"^[\w.-]+(?:/[\w.*-]+)*/?$")


def _paths_and_names(text: str):
    """(paths, dotted names) in backticks: a path starts with a top-level entry of the repository and has a
    suffix or a trailing slash (so HDF5 names such as sim/path_counts are not paths); a name starts with a
    package and is read up to the first character that is not part of a dotted identifier."""
    paths, names = set(), set()
    for a, b in BACKTICKED.findall(FENCED.sub("", text)):
        for token in (a or b).split():
            token = token.strip(",;:()")
            if "/" in token and PATH.match(token) and token.split("/")[0] in TOP:
                last = token.rstrip("/").rsplit("/", 1)[-1]
                if token.endswith("/") or "." in last:
                    paths.add(token)
            m = DOTTED.match(token)
            if m and "/" not in token and m.group(1).rsplit(".", 1)[-1] not in FILE_SUFFIXES:
                names.add(m.group(1))
    return paths, names


def _resolves(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError:
            continue
        for attr in parts[i:]:
            if hasattr(obj, attr):
                obj = getattr(obj, attr)
            elif attr in getattr(obj, "__dataclass_fields__", {}):   # a field with a default factory
                obj = obj.__dataclass_fields__[attr]
            else:
                return False
        return True
    return False


def _path_exists(path: str) -> bool:
    if "*" in path:
        return any(ROOT.glob(path))
    return (ROOT / path).exists()


def _docstrings():
    for package in PACKAGES:
        for f in sorted((ROOT / package).rglob("*.py")):
            tree = ast.parse(f.read_text(), str(f))
            for node in ast.walk(tree):
                if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                    doc = ast.get_docstring(node, clean=False)
                    if doc:
                        yield f"{f.relative_to(ROOT)}:{getattr(node, 'lineno', 1)}", doc


def _missing(where: str, text: str) -> list[str]:
    paths, names = _paths_and_names(text)
    out = [f"{where}: path `{p}` does not exist" for p in sorted(paths) if not _path_exists(p)]
    return out + [f"{where}: `{n}` does not resolve" for n in sorted(names) if not _resolves(n)]


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_a_doc_names_only_what_exists(doc):
    text = doc.read_text()
    missing = _missing(str(doc.relative_to(ROOT)), text)
    for target in LINK.findall(text):
        if not re.match(r"^[a-z]+:", target) and not (doc.parent / target).exists():
            missing.append(f"{doc.relative_to(ROOT)}: link ({target}) does not exist")
    assert not missing, "\n".join(missing)


def test_docstrings_name_only_what_exists():
    missing = [m for where, doc in _docstrings() for m in _missing(where, doc)]
    assert not missing, "\n".join(missing)


def _signatures(text: str):
    """(name, argument source) of every backticked `package.module.function(arguments)`."""
    for a, b in BACKTICKED.findall(FENCED.sub("", text)):
        m = re.match(r"^\s*((?:%s)(?:\.\w+)+)\((.*?)\)(?:\s*->.*)?\s*$" % "|".join(PACKAGES), a or b, re.S)
        if m:
            yield m.group(1), re.sub(r"\s+\[[^\]]*\]", "", m.group(2))     # drop shape annotations


def _obj(name: str):
    module, _, attr = name.partition(".")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part) if hasattr(obj, part) else importlib.import_module(f"{obj.__name__}.{part}")
    return obj


def _signature_errors(name: str, args: str) -> list[str]:
    call = ast.parse(f"f({args})", mode="eval").body                  # fails if the doc's arguments are not Python
    given = [a.id if isinstance(a, ast.Name) else ast.unparse(a) for a in call.args]
    given += [("**" if k.arg is None else "") + (k.arg or ast.unparse(k.value)) for k in call.keywords]
    params = [p for p in inspect.signature(_obj(name)).parameters.values() if p.name != "self"]
    actual = [("**" if p.kind is p.VAR_KEYWORD else "*" if p.kind is p.VAR_POSITIONAL else "") + p.name
              for p in params]
    wrong = []
    if given != actual[:len(given)] or any(p.default is p.empty and p.kind is p.POSITIONAL_OR_KEYWORD
                                           for p in params[len(given):]):
        wrong.append(f"{name}({args}): the code has ({', '.join(actual)})")
    for k in call.keywords:
        p = next((p for p in params if p.name == k.arg), None)
        try:
            doc_default = ast.literal_eval(k.value)
        except ValueError:
            continue                                                   # e.g. mode="frame"|"world": a choice
        if p is not None and p.default != doc_default:
            wrong.append(f"{name}: {k.arg}={doc_default!r} in the doc, {p.default!r} in the code")
    return wrong


def test_contracts_signatures_are_the_codes():
    found = list(_signatures((ROOT / "docs" / "CONTRACTS.md").read_text()))
    wrong = [w for name, args in found for w in _signature_errors(name, args)]
    assert len(found) >= 10 and not wrong, "\n".join(wrong)


def test_the_checker_catches_a_wrong_name_and_a_wrong_path():
    assert _missing("x", "`millipcd.imaging.range.range_fft` and `sim/fmcw.py`") == []
    assert _missing("x", "`millipcd.imaging.range.range_fftt`, `sim/fmcw2.py` and `millipcd.nomodule.f`") == [
        "x: path `sim/fmcw2.py` does not exist", "x: `millipcd.imaging.range.range_fftt` does not resolve",
        "x: `millipcd.nomodule.f` does not resolve"]
    assert _missing("x", "`sim/path_counts` (an HDF5 name), `cap.adc[i]`, `meshes/GROUP.ply`") == []
    # range_fft without its radar= parameter, and with a wrong default
    assert _signature_errors("millipcd.imaging.range.range_fft", 'adc, window="hann", pad=1')
    assert _signature_errors("millipcd.imaging.range.range_fft", "adc, radar=None, window='hamming'")
    assert not _signature_errors("millipcd.imaging.range.range_fft", "adc, radar=None, window='hann'")
