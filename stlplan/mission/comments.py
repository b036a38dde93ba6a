r"""Comments carried from a mission file into its canonical text (``stlplan fmt``).

The canonical text (``printer.mission_text``) is printed from the Mission, which keeps
no comments; ``keep_comments`` puts the source's comments back. Both texts are cut into
statements: a statement starts on a line outside every bracket whose first word is a
statement keyword, and runs to the next one. Each statement has a key, its keyword and,
for declarations, its name (``("agent", "r1")``, ``("workspace",)``); a ``require`` is
keyed by its place among the requirements (``("require", "2")`` for the second), since
the canonical text names the unlabelled ones (``r1``, ...) and keeps their order.
Every comment of a source statement (the full-line comments above it and the ``# ...``
ends of its lines, in order) goes above the canonical statement
with the same key; the comments of a statement the canonical text does not have (a
``param``, whose values are filled in) go above the next one it has, and the comments
after the last statement stay at the end. So no comment is lost, and since ``#``
always starts a comment in the mission language, the result loads to the same mission
as the canonical text.

>>> src = "# my mission\nmission m  # name\ntime step 1 horizon 5\n"
>>> print(keep_comments(src, "mission m\ndialect STL\ntime step 1 horizon 5\n"), end="")
# my mission
# name
mission m
dialect STL
time step 1 horizon 5
"""

from __future__ import annotations

#: the words that start a statement of the mission language (grammars/mission.lark)
KEYWORDS = frozenset({"mission", "dialect", "time", "workspace", "region", "obstacle",
                      "agent", "require", "minimize", "maximize", "network", "coordinate",
                      "formation", "path", "option", "param"})
#: statements whose key includes their name (the word after the keyword)
NAMED = frozenset({"agent", "region", "obstacle", "path", "option", "param", "coordinate"})

Key = tuple[str, ...]


def _split(line: str) -> tuple[str, str | None]:
    """(code, comment): ``#`` always starts a comment in the mission language."""
    code, sep, rest = line.partition("#")
    return code, ("#" + rest).rstrip() if sep else None


def _key(code: str) -> Key | None:
    words = code.replace(":", " : ").replace("=", " = ").split()
    if not words or words[0] not in KEYWORDS:
        return None
    if words[0] in NAMED and len(words) > 1:
        return (words[0], words[1])
    return (words[0],)


def _statements(text: str) -> tuple[list[tuple[Key, list[str]]], list[str]]:
    """Return the statements of ``text`` as (key, comments), and the comments after the last.

    Comments above a statement belong to it, as do the ``#`` ends of its lines.
    """
    out: list[tuple[Key, list[str]]] = []
    pending: list[str] = []
    depth = requires = 0
    for line in text.splitlines():
        code, comment = _split(line)
        key = _key(code) if depth == 0 else None
        if key == ("require",):
            requires += 1
            key = ("require", str(requires))
        if key is not None:
            out.append((key, pending))
            pending = []
        if comment is not None:
            if out and code.strip():
                out[-1][1].append(comment)
            else:
                pending.append(comment)
        depth = max(0, depth + sum(code.count(c) for c in "({[")
                    - sum(code.count(c) for c in ")}]"))
    return out, pending


def keep_comments(source: str, canonical: str) -> str:
    """Put the comments of ``source`` into ``canonical`` (comment-free) text.

    Each comment goes above the statement it belongs to (see the module docstring).

    Parameters
    ----------
    source : str
        The mission text as written, with its comments.
    canonical : str
        The same mission's canonical text (``printer.mission_text``), without comments.

    Returns
    -------
    str
        ``canonical`` with every comment of ``source`` above its statement, the comments
        after the last statement at the end; ends with a newline.
    """
    statements, trailing = _statements(source)
    wanted = {key for key, _ in _statements(canonical)[0]}
    above: dict[Key, list[str]] = {}
    carry: list[str] = []
    for key, comments in statements:
        carry += comments
        if key in wanted and carry:
            above.setdefault(key, []).extend(carry)
            carry = []
    trailing = carry + trailing
    out: list[str] = []
    placed: set[Key] = set()
    requires = 0
    for line in canonical.splitlines():
        top = _key(_split(line)[0]) if not line.startswith(" ") else None
        if top == ("require",):
            requires += 1
            top = ("require", str(requires))
        if top is not None and top not in placed:
            placed.add(top)
            out += above.get(top, [])
        out.append(line)
    out += trailing
    return "\n".join(out) + "\n"
