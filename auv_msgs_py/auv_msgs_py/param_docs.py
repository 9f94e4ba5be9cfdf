"""What a ROS parameter descriptor says about a dataclass field, read from the dataclass itself.

Both come from the one source the core already has, so nothing is typed twice:

- :func:`field_docs`: the field's description with its units — the comment on the field's line (and
  the comment-only lines that continue it, and ``#:`` lines just above it), the part of the class
  docstring that names it (````name````: up to the next ``;``, sentence end or bullet), and a
  ``name [unit]`` mention in the class or module docstring when the rest gives no unit.
- :func:`field_bounds`: the closed range a numeric field accepts, found by constructing the dataclass
  (its own validation: ``require_*``, the ``_MAXIMA`` tables) with the field moved towards ±1e300 (ints:
  ±int64): the numbers in the refusal message are tried as the bound first, else bisection over the
  floats (exact). An exclusive bound (``> 0``) is reported as the closed one at the same number: a ROS
  range only pre-filters, the dataclass still refuses 0 with its own message. A side whose refusal
  names another field (``escape_depth < collision_margin``) depends on that field and gets no bound.

Both are cached per class, probe the class defaults, and ignore tuple, string, bool and optional fields
(ROS applies ranges to scalar integers and doubles only).

Working both out reads and parses the class's source and builds the class ~100 times: ~0.1-0.25 s CPU
per node at every start, for the same answer each time. So the answer is also kept on disk
(``<cache>/param_docs/<module>.<class>-<key>.json``, ``auv_core.cache_dir``), keyed by a hash of the
Python version and the sources of every module that can change it: this file and the packages
``auv_core``, ``auv_msgs_py`` and the class's own (an edit anywhere there is a new key; the old file is
removed when the new one is written). Classes without a source file or defined inside a function (two
may share a name) are not kept. A cache that cannot be read or written is recomputed, never an error.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import glob
import hashlib
import inspect
import io
import json
import math
import os
import re
import struct
import sys
import tempfile
import textwrap
import tokenize
import typing
import warnings
from pathlib import Path

from auv_core.cache_dir import default_cache_dir

#: rcl's integer parameters are int64.
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
#: How far a float field is pushed to find whether it is bounded.
FAR_FLOAT = 1e300
#: A description is cut to this many characters.
MAX_DESCRIPTION = 300


def _comments(cls) -> dict[str, str]:
    """{field: the comments on and around its line in the class body}."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    by_line: dict[int, str] = {}
    sphinx: set[int] = set()  # lines of "#:" comments (documentation of what follows)
    code_lines: set[int] = set()
    try:
        for tok in tokenize.generate_tokens(io.StringIO(source).readline):
            if tok.type == tokenize.COMMENT:
                by_line[tok.start[0]] = tok.string.lstrip("#:").strip()
                if tok.string.startswith("#:"):
                    sphinx.add(tok.start[0])
            elif tok.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT,
                                  tokenize.ENDMARKER):
                code_lines.update(range(tok.start[0], tok.end[0] + 1))
    except (tokenize.TokenError, IndentationError, SyntaxError):
        return {}
    try:
        body = ast.parse(source).body[0]
    except (SyntaxError, IndexError):
        return {}
    out: dict[str, str] = {}
    used: set[int] = set()
    statements = [s for s in getattr(body, "body", []) if hasattr(s, "lineno")]
    for k, stmt in enumerate(statements):
        end = stmt.end_lineno or stmt.lineno
        following = statements[k + 1].lineno if k + 1 < len(statements) else end + 1000
        parts: list[str] = []
        if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
            above = stmt.lineno - 1  # "#:" comment-only lines right above the field
            while above in sphinx and above not in code_lines and above not in used:
                parts.insert(0, by_line[above])
                above -= 1
            parts += [by_line[n] for n in range(stmt.lineno, end + 1) if n in by_line]
        line = end + 1  # comment-only lines continuing a trailing comment, up to the next statement
        if end in by_line:
            while line in by_line and line not in code_lines and line not in sphinx and line < following:
                parts.append(by_line[line])
                used.add(line)
                line += 1
        text = " ".join(p for p in parts if p)
        if text and isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
            out[stmt.target.id] = text
    return out


def _docstring_part(doc: str, name: str) -> str:
    """The part of ``doc`` that names ````name```` (the bullet or sentence that starts with it if any),
    or ""."""
    needle = re.compile(rf"``{re.escape(name)}(?![\w])")
    found = []
    for chunk in re.split(r"\n\s*[-*] ", "\n" + doc):
        flat = " ".join(chunk.split())
        match = needle.search(flat)
        if match is None:
            continue
        rest = flat[match.start():]
        cut = [m.start() for m in re.finditer(r";\s|\.\s+(?=[A-Z`])", rest)]
        part = (rest[: cut[0] + 1] if cut else rest).rstrip(";").strip()
        if match.start() == 0:
            return part
        found.append(part)
    return found[0] if found else ""


def _unit_hint(texts: list[str], name: str) -> str:
    for text in texts:
        match = re.search(rf"(?<![\w.]){re.escape(name)}`{{0,2}} \[([^\]]{{1,20}})\]", text)
        if match:
            return f"[{match.group(1)}]"
    return ""


def field_docs(cls) -> dict[str, str]:
    """{field name: description with units} for every init field of the dataclass ``cls``."""
    return _described(cls)[0]


def _field_docs(cls) -> dict[str, str]:
    comments = _comments(cls)
    doc = inspect.getdoc(cls) or ""
    module_doc = getattr(sys.modules.get(cls.__module__), "__doc__", None) or ""
    try:
        hints = typing.get_type_hints(cls)
    except (NameError, TypeError, AttributeError):  # a hint that does not resolve: the text lacks the type
        hints = {}
    out = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        parts = [p for p in (_docstring_part(doc, f.name), comments.get(f.name, "")) if p]
        text = " — ".join(parts)
        if "[" not in text:
            unit = _unit_hint([doc, module_doc], f.name)
            text = f"{text} {unit}".strip()
        kind = getattr(hints.get(f.name), "__name__", None) or str(hints.get(f.name, f.type))
        text = f"{cls.__name__}.{f.name} ({kind}): {text}" if text else f"{cls.__name__}.{f.name} ({kind})"
        out[f.name] = text if len(text) <= MAX_DESCRIPTION else text[: MAX_DESCRIPTION - 3] + "..."
    return out


# --- bounds ---------------------------------------------------------------------------------------


def _key(x: float) -> int:
    """An integer with the floats' order (for exact bisection between two floats)."""
    i = struct.unpack("<q", struct.pack("<d", x))[0]
    return i if i >= 0 else -(i & 0x7FFF_FFFF_FFFF_FFFF)


def _float(k: int) -> float:
    bits = k if k >= 0 else (-k) | (1 << 63)
    return struct.unpack("<d", struct.pack("<Q", bits))[0]


class _Probe:
    """Builds ``cls`` from its defaults with one field changed: accepted or the refusal message."""

    def __init__(self, cls) -> None:
        self.cls = cls
        self.names = [f.name for f in dataclasses.fields(cls) if f.init]
        self._seen: dict[tuple[str, type, object], str | None] = {}

    def refusal(self, name: str, value) -> str | None:
        key = (name, type(value), value)
        if key not in self._seen:
            self._seen[key] = self._build(name, value)
        return self._seen[key]

    def _build(self, name: str, value) -> str | None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                self.cls(**{name: value})
            except (TypeError, ValueError, OverflowError, ArithmeticError) as err:
                return str(err) or type(err).__name__
        return None

    def couples(self, name: str, message: str) -> bool:
        """Whether a refusal of ``name`` names another field (a bound that depends on it)."""
        return any(other != name and re.search(rf"(?<![\w.]){re.escape(other)}(?![\w])", message)
                   for other in self.names)


def _side(probe: _Probe, name: str, default, far) -> float | int | None:
    """The bound of ``name`` on the side of ``far`` (None: unbounded or depends on another field)."""
    message = probe.refusal(name, far)
    if message is None or probe.couples(name, message):
        return None
    bound = _bound(probe, name, default, far, message)
    integer = isinstance(default, int)
    beyond = bound + (1 if far > default else -1) if integer else math.nextafter(bound, far)
    first_refused = probe.refusal(name, bound) or probe.refusal(name, beyond) or ""
    return None if probe.couples(name, first_refused) else bound


def _bound(probe: _Probe, name: str, default, far, message: str) -> float | int:
    integer = isinstance(default, int)
    toward = 1 if far > default else -1
    # The numbers in the message, tried as the bound (inclusive, then exclusive) before bisecting.
    for text in re.findall(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", message):
        try:
            candidate = int(text) if integer else float(text)
        except ValueError:
            continue
        if integer and not float(text).is_integer():
            continue
        if not (default <= candidate <= far if toward > 0 else far <= candidate <= default):
            continue
        beyond = candidate + toward if integer else math.nextafter(candidate, far)
        inside = candidate - toward if integer else math.nextafter(candidate, default)
        if probe.refusal(name, candidate) is None and probe.refusal(name, beyond) is not None:
            return candidate  # inclusive
        if probe.refusal(name, candidate) is not None and probe.refusal(name, inside) is None:
            return candidate  # exclusive: reported closed (the dataclass refuses it itself)
    # Bisection between the accepted default and the refused far value.
    if integer:
        low_i, high_i = int(default), int(far)
        while abs(high_i - low_i) > 1:
            mid = (low_i + high_i) // 2
            low_i, high_i = (mid, high_i) if probe.refusal(name, mid) is None else (low_i, mid)
        return low_i
    good_k, bad_k = _key(float(default)), _key(float(far))
    while abs(bad_k - good_k) > 1:
        mid = (good_k + bad_k) // 2
        good_k, bad_k = (mid, bad_k) if probe.refusal(name, _float(mid)) is None else (good_k, mid)
    refused = _float(bad_k)
    # a round exclusive bound is reported as itself
    return refused if refused == float(f"{refused:.12g}") else _float(good_k)


def field_bounds(cls) -> dict[str, tuple[float | int | None, float | int | None]]:
    """{field: (lowest, highest) accepted} for the scalar int and float fields of ``cls`` that have a
    bound on at least one side (None on an unbounded side); see the module docstring."""
    return _described(cls)[1]


def _field_bounds(cls) -> dict[str, tuple[float | int | None, float | int | None]]:
    try:
        defaults = cls()
    except (TypeError, ValueError):
        return {}
    probe = _Probe(cls)
    out: dict[str, tuple[float | int | None, float | int | None]] = {}
    for name in probe.names:
        default = getattr(defaults, name)
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            continue
        if isinstance(default, int):
            low, high = _side(probe, name, default, INT64_MIN), _side(probe, name, default, INT64_MAX)
        else:
            if not math.isfinite(default):
                continue
            low, high = _side(probe, name, default, -FAR_FLOAT), _side(probe, name, default, FAR_FLOAT)
        if low is not None or high is not None:
            out[name] = (low, high)
    return out


# --- the cache on disk ----------------------------------------------------------------------------

Bounds = dict[str, tuple[float | int | None, float | int | None]]

#: The packages whose sources key every class's entry (besides the class's own package).
KEY_PACKAGES = ("auv_core", "auv_msgs_py")


@functools.cache
def _described(cls) -> tuple[dict[str, str], Bounds]:
    """(field_docs, field_bounds) of ``cls``: from the disk cache when it holds them for these sources,
    else worked out (and stored)."""
    path = _cache_file(cls)
    cached = _read(path) if path is not None else None
    if cached is not None:
        return cached
    docs, bounds = _field_docs(cls), _field_bounds(cls)
    if path is not None:
        _write(path, docs, bounds)
    return docs, bounds


def cache_directory() -> Path:
    """Where the entries are kept."""
    return default_cache_dir() / "param_docs"


@functools.cache
def _package_digest(package: str) -> str:
    """sha256 of the .py files of the top-level package (or module) ``package`` as imported ("" when it
    has no source on disk)."""
    module = sys.modules.get(package)
    if module is None:
        return ""
    roots = [Path(p) for p in getattr(module, "__path__", [])]
    if not roots:
        file = getattr(module, "__file__", None)
        if not file:
            return ""
        roots = [Path(file)]
    digest = hashlib.sha256()
    for root in roots:
        files = sorted(root.rglob("*.py")) if root.is_dir() else [root]
        for file in files:
            try:
                digest.update(str(file.relative_to(root)).encode() + b"\0" + file.read_bytes() + b"\0")
            except (OSError, ValueError):
                return ""
    return digest.hexdigest()


def _cache_file(cls) -> Path | None:
    """The entry of ``cls`` for the current sources; None for a class that is not kept."""
    if "<locals>" in cls.__qualname__:
        return None
    top = cls.__module__.partition(".")[0]
    digests = [_package_digest(p) for p in dict.fromkeys((*KEY_PACKAGES, top))]
    if not all(digests):
        return None
    key = hashlib.sha256("\0".join([sys.version, *digests]).encode()).hexdigest()[:20]
    return cache_directory() / f"{cls.__module__}.{cls.__qualname__}-{key}.json"


def _read(path: Path) -> tuple[dict[str, str], Bounds] | None:
    """The entry at ``path``; None when absent or not the shape written by :func:`_write`."""
    try:
        data = json.loads(path.read_text())
        docs, bounds = data["docs"], data["bounds"]
        if not (isinstance(docs, dict) and all(isinstance(v, str) for v in docs.values())
                and isinstance(bounds, dict)):
            return None
        out: Bounds = {}
        for name, pair in bounds.items():
            low, high = pair
            if not all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))
                       for v in (low, high)):
                return None
            out[name] = (low, high)
        return docs, out
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def _write(path: Path, docs: dict[str, str], bounds: Bounds) -> None:
    """Store an entry (atomically: readers in other processes see the old state or the whole new one)
    and remove the class's entries for other sources. Failing to is not an error."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump({"docs": docs, "bounds": bounds}, f)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        stem = path.name.rsplit("-", 1)[0]
        for old in path.parent.glob(f"{glob.escape(stem)}-*.json"):
            if old != path and old.name.rsplit("-", 1)[0] == stem:
                old.unlink(missing_ok=True)
    except OSError:
        pass

