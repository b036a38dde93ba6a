"""Reading and writing files, and the one JSON layer (strict writer, validating reader).

Outputs are checked before any work, written atomically with the umask's permissions,
never over an input; JSON is written strictly (RFC 8259: no NaN or Infinity literals)
by ``dumps_json`` and read by ``read_json``, which validates the document against its
JSON Schema file (``stlplan/schemas/``, docs/design.md "JSON schemas") and names the
file and the JSON path of the first problem.

Infinities in JSON (docs/design.md, "JSON"): a number that is +inf or -inf is written
as the string ``"inf"`` or ``"-inf"``; NaN (no value) is written as ``null``.
``json_number`` reads both back.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:                          # jsonschema is imported when a file is read
    from jsonschema import ValidationError

# json, tempfile and jsonschema are imported where they are used: ``stlplan check`` and
# ``--help`` import this module (check_writable) and must start fast (issue 20)

from stlplan.errors import StlplanError

#: how +inf and -inf are spelled in every JSON file stlplan writes
JSON_INF, JSON_NEG_INF = "inf", "-inf"


def _target(path: Path) -> Path:
    """Return the file a write to ``path`` replaces: a symlink's target (the link is kept)."""
    return path.resolve() if path.is_symlink() else path


def _folder(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _tmp_prefix(target: Path) -> str:
    """Return the temporary file's name start: the target's name, cut short.

    Cut so that a target name near the file system's limit still leaves room for the
    random part.
    """
    return f".{target.name[:32]}."


def _same_file(a: str | Path, b: str | Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_writable(path: str | Path, inputs: tuple[str | Path, ...] = (),
                   option: str | None = None) -> None:
    """Refuse, before any work, an output ``path`` that ``write_atomic`` could not write.

    The folder's writability is probed by creating (and removing) an empty temporary
    file, which also covers read-only file systems and a superuser, for whom permission
    bits say nothing.

    Parameters
    ----------
    path : str or Path
        The output file.
    inputs : tuple of str or Path, default ()
        The command's input files, which ``path`` must not be.
    option : str, optional
        The option that named ``path`` (e.g. ``--plot``), to head the message.

    Raises
    ------
    StlplanError
        If ``path`` is a directory, its folder is missing or unwritable, it is a
        read-only file, or it is one of ``inputs``.
    """
    head = f"{option}: " if option else ""
    try:
        _check_writable(Path(path), inputs, head)
    except OSError as exc:              # a name too long, a loop of links, ...
        raise StlplanError(f"{head}cannot write {path}: {exc.strerror or exc}") from None


def _check_writable(path: Path, inputs: tuple[str | Path, ...], head: str) -> None:
    import tempfile
    for src in inputs:
        if _same_file(src, path):
            raise StlplanError(f"{head}refusing to overwrite the input file {src}")
    if path.is_dir():
        raise StlplanError(f"{head}{path} is a directory; expected a file name")
    if path.exists() and not path.resolve().is_file():
        if not os.access(path, os.W_OK):
            raise StlplanError(f"{head}cannot write {path}: permission denied")
        return                                   # a device or a pipe: written straight to
    target = _target(path)
    if target.exists() and not os.access(target, os.W_OK):
        raise StlplanError(f"{head}{path} exists and is read-only; expected a file "
                           "stlplan may replace")
    folder = _folder(target)
    if not folder.is_dir():
        raise StlplanError(f"{head}cannot write {path}: no such folder {folder}")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=_tmp_prefix(target), suffix=".tmp")
    except OSError as exc:
        raise StlplanError(f"{head}cannot write {path}: the folder {folder} is not "
                           f"writable ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def _mode_for(target: Path) -> int:
    """Return the permissions a new file gets (0o666 less the umask), or the replaced file's."""
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_atomic(path: str | Path, data: str | bytes, inputs: tuple[str | Path, ...] = ()) -> None:
    """Write ``data`` to ``path`` atomically: a temporary file in the same folder, renamed.

    A reader never sees half a file; the file gets the permissions any other tool would
    give it (the umask, or the replaced file's mode). A device or pipe (``/dev/stdout``)
    is written directly.

    Parameters
    ----------
    path : str or Path
        The output file.
    data : str or bytes
        The contents (text is written as UTF-8).
    inputs : tuple of str or Path, default ()
        Files that must not be overwritten (the command's inputs).

    Raises
    ------
    StlplanError
        On any failure (naming the path), leaving no temporary file behind; see
        ``check_writable``.
    """
    import tempfile
    path = Path(path)
    check_writable(path, inputs)
    binary = isinstance(data, bytes)
    mode, encoding = ("wb", None) if binary else ("w", "utf-8")
    if path.exists() and not path.resolve().is_file():
        # a device or pipe (/dev/stdout, a FIFO): nothing to replace, write straight to it
        try:
            with open(path, mode, encoding=encoding) as fh:
                fh.write(data)
        except OSError as exc:
            raise StlplanError(f"cannot write {path}: {exc.strerror or exc}") from None
        return
    target = _target(path)
    perms = _mode_for(target)
    try:
        fd, tmp = tempfile.mkstemp(dir=_folder(target), prefix=_tmp_prefix(target),
                                   suffix=".tmp")
    except OSError as exc:
        raise StlplanError(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, mode, encoding=encoding) as fh:
            fh.write(data)
        os.chmod(tmp, perms)
        os.replace(tmp, target)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise StlplanError(f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def strict(value: Any) -> Any:
    """Replace every non-finite float in ``value`` by its JSON spelling.

    +-inf becomes ``"inf"``/``"-inf"``, NaN becomes None, in nested dicts, lists and
    tuples (tuples become lists).

    Parameters
    ----------
    value : Any
        Dicts, lists, tuples, numbers, strings.

    Returns
    -------
    Any
        The same structure, with only finite floats.

    Examples
    --------
    >>> strict({"rho": float("inf"), "gap": float("nan"), "t": (0.5, 1.0)})
    {'rho': 'inf', 'gap': None, 't': [0.5, 1.0]}
    """
    if isinstance(value, float):
        if math.isnan(value):
            return None
        return value if math.isfinite(value) else (JSON_INF if value > 0 else JSON_NEG_INF)
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    return value


def dumps_json(body: Any) -> str:
    """Serialise ``body`` as strict JSON text (RFC 8259), infinities encoded by ``strict``.

    Parameters
    ----------
    body : Any
        A JSON-able structure (dicts, lists, tuples, numbers, strings, None).

    Returns
    -------
    str
        Indented JSON text ending in a newline; never a NaN or Infinity literal.
    """
    import json
    return json.dumps(strict(body), indent=1, allow_nan=False) + "\n"


def json_number(v: Any, where: str) -> float | None:
    """Read back a number written by ``strict``: a number, ``"inf"``/``"-inf"`` or null.

    Parameters
    ----------
    v : Any
        The JSON value.
    where : str
        Where it stands (file and JSON path), for the message.

    Returns
    -------
    float or None
        The number (None for null).

    Raises
    ------
    StlplanError
        On anything else (a boolean, a string, an object), naming ``where``.

    Examples
    --------
    >>> json_number("-inf", "plan.json: robustness")
    -inf
    """
    import json
    if v is None:
        return None
    if v == JSON_INF:
        return math.inf
    if v == JSON_NEG_INF:
        return -math.inf
    if not isinstance(v, bool) and isinstance(v, (int, float)):
        try:
            return float(v)
        except OverflowError:           # an integer with hundreds of digits
            pass
    raise StlplanError(f"{where}: expected a number, \"inf\", \"-inf\" or null, got "
                       f"{json.dumps(v)[:40]}")


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not JSON (RFC 8259); stlplan writes infinities as "
                     f"\"{JSON_INF}\" and \"{JSON_NEG_INF}\", no value as null")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"the key {key!r} appears twice in one object (only the last "
                             "would count: an edit lost?)")
        out[key] = value
    return out


#: the JSON Schema files (draft 2020-12), one per document kind and version: schema
#: ``stlplan.NAME/V`` is the file ``NAME-V.json`` (``common.json``: shared definitions)
SCHEMA_DIR = Path(__file__).resolve().with_name("schemas")


def schema_file(name: str) -> Path:
    """Return the JSON Schema file of schema ``name``: ``stlplan.plan/2`` -> ``plan-2.json``.

    Parameters
    ----------
    name : str
        The schema's name, ``stlplan.FAMILY/VERSION`` (a document's ``schema`` field).

    Returns
    -------
    pathlib.Path
        ``FAMILY-VERSION.json`` in the package's ``schemas`` folder (it may not exist).

    Examples
    --------
    >>> schema_file("stlplan.campaign.row/1").name
    'campaign.row-1.json'
    """
    family, _, version = name.removeprefix("stlplan.").partition("/")
    return SCHEMA_DIR / f"{family}-{version}.json"


@functools.cache
def load_schema(name: str) -> dict[str, Any]:
    """Load the JSON Schema (a dict) of schema ``name``; an unknown name is a bug (KeyError).

    Parameters
    ----------
    name : str
        The schema's name, ``stlplan.FAMILY/VERSION``.

    Returns
    -------
    dict of str to Any
        The parsed schema (cached: callers must not modify it).

    Raises
    ------
    KeyError
        If the package has no schema file of that name.
    """
    import json
    path = schema_file(name)
    if not path.is_file():
        raise KeyError(f"no schema file {path} for {name!r}")
    return json.loads(path.read_text(encoding="utf-8"))


@functools.cache
def _validator(name: str) -> Any:
    """Build a jsonschema validator of schema ``name``.

    Its ``urn:stlplan:...`` references are resolved among the package's schema files
    (never fetched from the network).
    """
    import json

    from jsonschema import Draft202012Validator
    from referencing import Registry, Resource
    files = [json.loads(f.read_text(encoding="utf-8")) for f in sorted(SCHEMA_DIR.glob("*.json"))]
    registry: Registry = Registry().with_resources(
        (body["$id"], Resource.from_contents(body)) for body in files)
    return Draft202012Validator(load_schema(name), registry=registry)


def show_json(v: Any) -> str:
    """Spell a JSON value as a file would, cut to 40 characters (for messages).

    Parameters
    ----------
    v : Any
        A JSON-serialisable value.

    Returns
    -------
    str
        Its ``json.dumps`` text, or its first 37 characters and ``...``.
    """
    import json
    text = json.dumps(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _names(schema: str | Sequence[str]) -> tuple[str, ...]:
    return (schema,) if isinstance(schema, str) else tuple(schema)


def read_json(path: str | Path, schema: str | Sequence[str]) -> Any:
    """Read the JSON document in the file ``path`` and validate it against ``schema``.

    Parameters
    ----------
    path : str or Path
        The JSON file.
    schema : str or sequence of str
        A schema name such as ``stlplan.plan/2``, or several accepted versions, newest
        last.

    Returns
    -------
    Any
        The parsed, valid document.

    Raises
    ------
    StlplanError
        On a missing, unreadable, binary, non-JSON (NaN/Infinity literals included),
        absurdly nested or invalid document, naming the file and, for an invalid one,
        the JSON path of the first problem (``validate``).
    """
    what = load_schema(_names(schema)[-1])["title"]
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StlplanError(f"no such {what} file: {path}") from None
    except IsADirectoryError:
        raise StlplanError(f"{path}: is a directory; expected a {what} file (JSON)") from None
    except UnicodeDecodeError:
        raise StlplanError(f"{path}: not a {what} file: not UTF-8 text (binary?)") from None
    except OSError as exc:
        raise StlplanError(f"cannot read {what} file {path}: {exc.strerror or exc}") from None
    return loads_json(text, str(path), schema)


def loads_json(text: str, source: str, schema: str | Sequence[str]) -> Any:
    """Parse and validate JSON ``text`` already read from ``source`` (see ``read_json``).

    Parameters
    ----------
    text : str
        The JSON text.
    source : str
        Where it came from (a file name), for messages.
    schema : str or sequence of str
        The accepted schema name(s), newest last.

    Returns
    -------
    Any
        The parsed, valid document.

    Raises
    ------
    StlplanError
        As ``read_json``, with line:column for text that is not JSON.
    """
    import json
    what = load_schema(_names(schema)[-1])["title"]
    try:
        body = json.loads(text, parse_constant=_reject_constant,
                          object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise StlplanError(f"{source}:{exc.lineno}:{exc.colno}: not JSON: {exc.msg}") from None
    except ValueError as exc:
        raise StlplanError(f"{source}: not JSON: {exc}") from None
    except RecursionError:
        raise StlplanError(f"{source}: not a {what} file: JSON nested too deeply") from None
    validate(body, schema, source)
    return body


def validate(body: Any, schema: str | Sequence[str], source: str) -> str:
    """Check the parsed document ``body`` against ``schema``.

    A document of a versioned kind names its schema in its ``"schema"`` field, which must
    be one of the accepted names.

    Parameters
    ----------
    body : Any
        The parsed JSON document.
    schema : str or sequence of str
        One schema name, or the accepted versions, newest last.
    source : str
        Where the document came from, for messages.

    Returns
    -------
    str
        The schema name it was checked against.

    Raises
    ------
    StlplanError
        ``SOURCE: malformed WHAT: PATH: expected ..., got ...`` for the first problem
        (the shallowest; within ``anyOf`` the deepest branch), or a ``"schema"`` field
        that is not one of the accepted names.
    """
    names = _names(schema)
    what = load_schema(names[-1])["title"]
    name = names[-1]
    if "schema" in load_schema(name).get("properties", {}):
        got = body.get("schema") if isinstance(body, dict) else None
        if got not in names:
            said = f", got {show_json(got)}" if isinstance(body, dict) and "schema" in body \
                else ""
            raise StlplanError(f"{source}: not a stlplan {what}: schema: expected "
                               + " or ".join(repr(n) for n in names) + said)
        name = got
    try:
        errors = list(_validator(name).iter_errors(body))
    except RecursionError:
        raise StlplanError(f"{source}: not a {what} file: JSON nested too deeply") from None
    if errors:
        first = min(errors, key=lambda e: len(e.absolute_path))
        raise StlplanError(f"{source}: malformed {what}: {_describe(first)}")
    return name


def json_path(parts: Sequence[str | int]) -> str:
    """Spell a location in a document as stlplan's messages do: ``agents.r.times[3]``.

    Parameters
    ----------
    parts : Sequence of str or int
        The keys (str) and list indices (int) from the document's root.

    Returns
    -------
    str
        The keys joined by dots, the indices in brackets; empty for the root.

    Examples
    --------
    >>> json_path(["agents", "r", "times", 3])
    'agents.r.times[3]'
    """
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _describe(error: ValidationError) -> str:
    """Describe one validation error as ``PATH: expected DESCRIPTION, got VALUE``.

    DESCRIPTION is the schema's ``description`` of the failing part; for an ``anyOf``
    whose branches fail deeper than it, the deepest branch's error is described (a bad
    field inside an optional object).
    """
    deeper = [e for e in error.context or () if len(e.absolute_path) > len(error.absolute_path)]
    if deeper:
        return _describe(max(deeper, key=lambda e: len(e.absolute_path)))
    where = list(error.absolute_path)
    if error.validator == "required":
        missing = next(k for k in error.validator_value if k not in error.instance)
        return f"{json_path([*where, missing])}: missing"
    if error.validator == "additionalProperties" and error.validator_value is False:
        known = error.schema.get("properties", {})
        extra = next(k for k in error.instance if k not in known)
        return f"{json_path([*where, extra])}: no such field (fields: {', '.join(known)})"
    description = error.schema.get("description") if isinstance(error.schema, dict) else None
    head = json_path(where) or "the document"
    if description:
        return f"{head}: expected {description}, got {show_json(error.instance)}"
    return f"{head}: {error.message[:200]}"
