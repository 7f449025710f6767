"""Automata to and from text: Graphviz dot, libFAUDES ``.gen``, and plain JSON dicts.

States are exported as ``str(state)``; two states with the same string are an error
(call :meth:`Automaton.relabel` first). In ``.gen`` files names must be libFAUDES symbols
(printable ASCII without blanks, ``"`` or ``#``): event names that are not raise
:class:`SupervisorError`; state names that are not are sanitised (blanks dropped, bad
characters replaced by ``_``, clashes numbered), since state names only label.

:func:`to_gen` writes what libFAUDES' ``Generator::Write()`` writes for the same
generator (a ``System``: controllable events carry the ``+C+`` attribute), statistics
comment and column layout included. :func:`from_gen` is a tokenizer plus a recursive
parser for that format, including anonymous (integer) states, ``name#index`` and
``<Consecutive>`` ranges; attributes other than controllability are skipped.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import SupervisorError, did_you_mean
from .automaton import Automaton, State

# ----------------------------------------------------------------------------- names


def _string_names(a: Automaton) -> dict[State, str]:
    names = {s: str(s) for s in a.states}
    if len(set(names.values())) != len(names):
        seen: dict[str, State] = {}
        for s, text in names.items():
            if text in seen:
                raise SupervisorError(
                    f"automaton {a.name!r}: states {seen[text]!r} and {s!r} both export as "
                    f"{text!r}; relabel() the automaton first"
                )
            seen[text] = s
    return names


# ----------------------------------------------------------------------------- dot


def _dot_id(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_dot(a: Automaton, name: str | None = None) -> str:
    """Graphviz dot text: marked states are double circles, uncontrollable edges dashed,
    the initial state is pointed at by an arrow from an invisible point."""
    names = _string_names(a)
    title = name if name is not None else (a.name or "automaton")
    lines = [f"digraph {_dot_id(title)} {{", "  rankdir=LR;", "  node [shape=circle];"]
    if a.initial is not None:
        lines.append('  "__initial__" [shape=point, label=""];')
        lines.append(f'  "__initial__" -> {_dot_id(names[a.initial])};')
    for s in a.states:
        shape = "doublecircle" if a.is_marked(s) else "circle"
        lines.append(f"  {_dot_id(names[s])} [shape={shape}];")
    for src, event, dst in a.transitions():
        style = "" if a.events[event] else ", style=dashed"
        edge = f"{_dot_id(names[src])} -> {_dot_id(names[dst])}"
        lines.append(f"  {edge} [label={_dot_id(event)}{style}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- .gen writing

_COLUMNS = 6  # tokens per line in libFAUDES' writer
_NAMELEN = 14  # a token is padded to at least this width, plus one separating blank


def is_faudes_symbol(text: str) -> bool:
    """True iff libFAUDES accepts *text* as a state or event name."""
    return bool(text) and all("!" <= c <= "~" and c not in '"#' for c in text)


def _sanitised_symbol(text: str) -> str:
    cleaned = "".join(
        "" if c.isspace() else ("'" if c == '"' else (c if "!" <= c <= "~" and c != "#" else "_"))
        for c in text
    )
    return cleaned or "_"


def _gen_state_names(a: Automaton) -> dict[State, str]:
    names: dict[State, str] = {}
    used: set[str] = set()
    for s in a.states:
        base = str(s)
        if is_faudes_symbol(base) and base not in used:
            names[s] = base
            used.add(base)
    for s in a.states:
        if s in names:
            continue
        base = candidate = _sanitised_symbol(str(s))
        k = 2
        while candidate in used:
            candidate, k = f"{base}_{k}", k + 1
        names[s] = candidate
        used.add(candidate)
    return names


def _escape(text: str) -> str:
    return (
        text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")
    )


def _gen_token(text: str) -> str:
    """A string token as libFAUDES writes it: quoted unless it starts with a letter."""
    body = _escape(text)
    return body if text[:1].isascii() and text[:1].isalpha() else f'"{body}"'


def _gen_line(tokens: list[str]) -> str:
    return " ".join(t.ljust(max(_NAMELEN, len(t) + 2)) for t in tokens) + "\n"


def _gen_section(tag: str, lines: list[str]) -> str:
    if not lines:
        return f"<{tag}/>\n"
    return f"<{tag}>\n" + "".join(lines) + f"</{tag}>\n\n"


def _wrapped(tokens: list[str]) -> list[str]:
    return [_gen_line(tokens[i : i + _COLUMNS]) for i in range(0, len(tokens), _COLUMNS)]


def to_gen(a: Automaton, name: str | None = None) -> str:
    """libFAUDES ``.gen`` text of *a* as a ``System`` (controllable events tagged ``+C+``)."""
    bad = [e for e in a.events if not is_faudes_symbol(e)]
    if bad:
        raise SupervisorError(
            f"automaton {a.name!r}: event names {bad!r} are not libFAUDES symbols "
            "(printable ASCII without blanks, '\"' or '#')"
        )
    title = a.name if name is None else name
    title = title or "Generator"
    names = _gen_state_names(a)
    order = {s: i for i, s in enumerate(a.states)}
    rank = {e: i for i, e in enumerate(a.events)}

    alphabet: list[str] = []
    for event, controllable in a.events.items():
        alphabet.append(_gen_token(event))
        if controllable:
            alphabet.append("+C+")
    transitions = sorted(a.transitions(), key=lambda t: (order[t[0]], rank[t[1]], order[t[2]]))
    marked = [s for s in a.states if a.is_marked(s)]
    head = "<Generator" + ("" if title == "Generator" else f' name="{_escape(title)}"')
    head += ' ftype="System">\n\n'
    stats = [
        ("States:", len(a)),
        ("Init/Marked:", f"{0 if a.initial is None else 1}/{len(marked)}"),
        ("Events:", len(a.events)),
        ("Transitions:", a.num_transitions),
        ("StateSymbols:", len(a)),
        ("Attrib. E/S/T:", f"{len(a.controllable)}/0/0"),
    ]
    comment = "% \n%  Statistics for " + _escape(title).replace("&quot;", '"') + "\n% \n"
    comment += "".join(f"%  {label:<15}{value}\n" for label, value in stats) + "% \n\n"
    body = _gen_section("Alphabet", _wrapped(alphabet))
    body += _gen_section("States", _wrapped([_gen_token(names[s]) for s in a.states]))
    triples = ((names[x], e, names[y]) for x, e, y in transitions)
    body += _gen_section("TransRel", [_gen_line([_gen_token(t) for t in tr]) for tr in triples])
    initial = [] if a.initial is None else [_gen_token(names[a.initial])]
    body += _gen_section("InitStates", _wrapped(initial))
    body += _gen_section("MarkedStates", _wrapped([_gen_token(names[s]) for s in marked]))
    return head + comment + body + "\n</Generator>\n"


# ----------------------------------------------------------------------------- .gen reading


@dataclass
class _Token:
    kind: str  # "begin", "end", "string", "int", "option"
    value: Any
    line: int
    attrs: dict[str, str] = field(default_factory=dict)


_ENTITIES = {"&amp;": "&", "&lt;": "<", "&gt;": ">", "&quot;": '"', "&apos;": "'"}
_ENTITY = re.compile(r"&[A-Za-z]+;")
_INTEGER = re.compile(r"[0-9]+|0x[0-9A-Fa-f]+")
_ATTRIBUTE = re.compile(r"""\s*([^\s=/>]+)\s*=\s*(?:"([^"]*)"|'([^']*)'|([^\s/>]+))""")


def _unescape(text: str) -> str:
    return _ENTITY.sub(lambda m: _ENTITIES.get(m.group(0), m.group(0)), text)


class _Lexer:
    def __init__(self, text: str, source: str) -> None:
        self.text, self.source = text, source
        self.pos, self.line = 0, 1

    def error(self, message: str, line: int | None = None) -> SupervisorError:
        return SupervisorError(f"{self.source}, line {line or self.line}: {message}")

    def _advance_to(self, end: int) -> str:
        chunk = self.text[self.pos : end]
        self.line += chunk.count("\n")
        self.pos = end
        return chunk

    def _find(self, needle: str, what: str) -> int:
        end = self.text.find(needle, self.pos)
        if end < 0:
            raise self.error(f"unterminated {what}")
        return end

    def tokens(self) -> list[_Token]:
        out: list[_Token] = []
        text, n = self.text, len(self.text)
        while True:
            while self.pos < n and text[self.pos].isspace():
                self._advance_to(self.pos + 1)
            if self.pos >= n:
                return out
            c, line = text[self.pos], self.line
            if c == "%":
                end = text.find("\n", self.pos)
                self._advance_to(n if end < 0 else end)
            elif c == "<":
                self._markup(out)
            elif c in "\"'":
                end = self.pos + 1
                while end < n and text[end] not in (c, "<", ">"):
                    end += 1
                if end >= n or text[end] != c:
                    start = text[self.pos : self.pos + 20]
                    raise self.error(f"unterminated quoted string starting {start!r}")
                value = self._advance_to(end)[1:]
                self._advance_to(end + 1)
                out.append(_Token("string", _unescape(value), line))
            elif c == "+":
                end = text.find("+", self.pos + 1)
                if end < 0:
                    raise self.error("unterminated option (missing closing '+')")
                value = self._advance_to(end)[1:]
                self._advance_to(end + 1)
                out.append(_Token("option", value, line))
            else:
                end = self.pos
                while end < n and not text[end].isspace() and text[end] not in "<>":
                    end += 1
                word = _unescape(self._advance_to(end))
                if _INTEGER.fullmatch(word):
                    out.append(_Token("int", int(word, 16 if word.startswith("0x") else 10), line))
                else:
                    out.append(_Token("string", word, line))

    def _markup(self, out: list[_Token]) -> None:
        text, line = self.text, self.line
        if text.startswith("<!--", self.pos):
            self._advance_to(self._find("-->", "XML comment") + 3)
        elif text.startswith("<?", self.pos):
            self._advance_to(self._find("?>", "processing instruction") + 2)
        elif text.startswith("<!", self.pos):
            self._advance_to(self._find(">", "declaration") + 1)
        elif text.startswith("</", self.pos):
            tag = self._advance_to(self._find(">", "end tag") + 1)[2:-1].strip()
            if not tag:
                raise self.error("empty end tag")
            out.append(_Token("end", tag, line))
        else:
            inner = self._advance_to(self._find(">", "tag") + 1)[1:-1]
            empty = inner.endswith("/")
            inner = inner[:-1] if empty else inner
            match = re.match(r"[^\s/>]+", inner)
            if not match:
                raise self.error(f"malformed tag <{inner}>", line)
            attrs: dict[str, str] = {}
            rest = inner[match.end() :]
            for m in _ATTRIBUTE.finditer(rest):
                value = next(v for v in m.groups()[1:] if v is not None)
                attrs[m.group(1)] = _unescape(value)
            if _ATTRIBUTE.sub("", rest).strip():
                raise self.error(f"malformed attributes in tag <{inner}>", line)
            out.append(_Token("begin", match.group(0), line, attrs))
            if empty:
                out.append(_Token("end", match.group(0), line))


_SECTION_ORDER = ["Alphabet", "States", "TransRel", "InitStates", "MarkedStates"]


class _GenParser:
    """Recursive-descent parser over the token list; builds an :class:`Automaton`."""

    def __init__(self, tokens: list[_Token], lexer: _Lexer) -> None:
        self.tokens, self.lexer, self.pos = tokens, lexer, 0
        self.automaton = Automaton()
        self.by_name: dict[str, State] = {}
        self.by_index: dict[int, State] = {}
        self.top_index = 0  # the largest index declared: a named state without one gets the next

    def error(self, message: str, token: _Token | None = None) -> SupervisorError:
        line = token.line if token else (self.tokens[-1].line if self.tokens else 1)
        return self.lexer.error(message, line)

    def peek(self) -> _Token | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def next(self, what: str) -> _Token:
        token = self.peek()
        if token is None:
            raise self.error(f"unexpected end of text, expected {what}")
        self.pos += 1
        return token

    def at_end(self, tag: str) -> bool:
        token = self.peek()
        if token is None:
            raise self.error(f"missing </{tag}>")
        if token.kind == "end":
            if token.value != tag:
                raise self.error(f"expected </{tag}>, found </{token.value}>", token)
            self.pos += 1
            return True
        return False

    def skip_section(self, begin: _Token) -> None:
        depth = 1
        while depth:
            token = self.next(f"</{begin.value}>")
            if token.kind == "begin":
                depth += 1
            elif token.kind == "end":
                depth -= 1

    def skip_attributes(self) -> None:
        while (token := self.peek()) is not None and token.kind in ("option", "begin"):
            if token.kind == "begin" and token.value == "Consecutive":
                return
            self.pos += 1
            if token.kind == "begin":
                self.skip_section(token)

    def parse(self) -> Automaton:
        root = self.next("<Generator>")
        if root.kind != "begin" or root.value not in ("Generator", "System"):
            raise self.error(f"expected <Generator>, found {root.value!r}", root)
        name = root.attrs.get("name", "")
        if (token := self.peek()) is not None and token.kind == "string":
            name = self.next("name").value  # the pre-2.20 layout: <Generator> "name"
        self.automaton.name = name
        seen: set[str] = set()
        readers = {
            "Alphabet": self.read_alphabet,
            "States": self.read_states,
            "TransRel": self.read_transitions,
            "InitStates": self.read_initial,
            "MarkedStates": self.read_marked,
        }
        while not self.at_end(root.value):
            token = self.next("a section")
            if token.kind != "begin":
                raise self.error(f"unexpected {token.kind} {token.value!r} between sections", token)
            reader = readers.get(token.value)
            if reader is None:
                self.skip_section(token)
                continue
            if token.value in seen:
                raise self.error(f"duplicate section <{token.value}>", token)
            later = [s for s in seen if _SECTION_ORDER.index(s) > _SECTION_ORDER.index(token.value)]
            if later:
                raise self.error(f"section <{token.value}> must come before <{later[0]}>", token)
            seen.add(token.value)
            reader()
        for required in ("Alphabet", "States", "TransRel"):
            if required not in seen:
                raise self.error(f"missing section <{required}>", root)
        if (token := self.peek()) is not None:
            raise self.error(f"text after </{root.value}>", token)
        return self.automaton

    def read_alphabet(self) -> None:
        a = self.automaton
        while not self.at_end("Alphabet"):
            token = self.next("an event")
            if token.kind != "string":
                found = f"{token.kind} {token.value!r}"
                raise self.error(f"expected an event name, found {found}", token)
            if token.value in a.events:
                raise self.error(f"event {token.value!r} declared twice", token)
            controllable = False
            if (option := self.peek()) is not None and option.kind == "option":
                controllable = "C" in option.value and "c" not in option.value
            self.skip_attributes()
            a.add_event(token.value, controllable)

    def declare(self, state: State, index: int, token: _Token) -> None:
        if index in self.by_index:
            raise self.error(f"state index {index} declared twice", token)
        if isinstance(state, str):
            if state in self.by_name:
                raise self.error(f"state {state!r} declared twice", token)
            self.by_name[state] = state
        self.by_index[index] = state
        self.top_index = max(self.top_index, index)
        self.automaton.add_state(state)

    def read_states(self) -> None:
        while not self.at_end("States"):
            token = self.next("a state")
            if token.kind == "int":
                self.declare(token.value, token.value, token)
            elif token.kind == "string":
                name, hash_, index = token.value.rpartition("#")
                if hash_ and index.isdigit() and name:
                    self.declare(name, int(index), token)
                else:
                    self.declare(token.value, self.top_index + 1, token)
            elif token.kind == "begin" and token.value == "Consecutive":
                for index in self.read_consecutive(token):
                    self.declare(index, index, token)
                continue
            else:
                raise self.error(f"expected a state, found {token.kind} {token.value!r}", token)
            self.skip_attributes()

    def read_consecutive(self, begin: _Token) -> range:
        first, last = self.next("first index"), self.next("last index")
        if first.kind != "int" or last.kind != "int" or first.value > last.value:
            raise self.error("<Consecutive> needs two ascending indices", begin)
        if not self.at_end("Consecutive"):
            raise self.error("<Consecutive> holds exactly two indices", begin)
        return range(first.value, last.value + 1)

    def resolve(self, token: _Token) -> State:
        if token.kind == "int":
            state = self.by_index.get(token.value)
            if state is None:
                raise self.error(f"unknown state index {token.value}", token)
            return state
        if token.kind == "string":
            name = token.value
            if name not in self.by_name and "#" in name:
                name = name.rpartition("#")[0]
            state = self.by_name.get(name)
            if state is None:
                hint = did_you_mean(name, self.by_name)
                raise self.error(f"unknown state {token.value!r}{hint}", token)
            return state
        raise self.error(f"expected a state, found {token.kind} {token.value!r}", token)

    def read_state_refs(self, tag: str) -> list[State]:
        states: list[State] = []
        while not self.at_end(tag):
            token = self.next("a state")
            if token.kind == "begin" and token.value == "Consecutive":
                for index in self.read_consecutive(token):
                    states.append(self.resolve(_Token("int", index, token.line)))
                continue
            states.append(self.resolve(token))
            self.skip_attributes()
        return states

    def read_transitions(self) -> None:
        a = self.automaton
        while not self.at_end("TransRel"):
            first = self.next("a transition")
            src = self.resolve(first)
            event = self.next("an event")
            if event.kind != "string" or event.value not in a.events:
                raise self.error(
                    f"unknown event {event.value!r}{did_you_mean(str(event.value), a.events)}",
                    event,
                )
            dst = self.resolve(self.next("a target state"))
            self.skip_attributes()
            try:
                a.add_transition(src, event.value, dst)
            except SupervisorError as exc:
                raise self.error(str(exc), first) from None

    def read_initial(self) -> None:
        states = self.read_state_refs("InitStates")
        if len(set(states)) > 1:
            raise self.error(f"more than one initial state {states!r}: not deterministic")
        self.automaton.set_initial(states[0] if states else None)

    def read_marked(self) -> None:
        for state in self.read_state_refs("MarkedStates"):
            self.automaton.set_marked(state)


def from_gen(text: str, source: str = "<gen text>") -> Automaton:
    """Parse libFAUDES ``.gen`` text; *source* names it in error messages.

    Named states become ``str`` states, anonymous ones their ``int`` index. Events are
    uncontrollable unless tagged with a ``C`` option (``+C+``). A nondeterministic or
    malformed generator raises :class:`SupervisorError` naming the line.
    """
    lexer = _Lexer(text, source)
    return _GenParser(lexer.tokens(), lexer).parse()


# ----------------------------------------------------------------------------- JSON


def to_json(a: Automaton) -> dict[str, Any]:
    """A plain, JSON-serialisable dict: name, states, initial, marked, events, transitions."""
    names = _string_names(a)
    return {
        "name": a.name,
        "states": [names[s] for s in a.states],
        "initial": None if a.initial is None else names[a.initial],
        "marked": [names[s] for s in a.states if a.is_marked(s)],
        "events": [{"name": e, "controllable": c} for e, c in a.events.items()],
        "transitions": [[names[x], e, names[y]] for x, e, y in a.transitions()],
    }


_JSON_KEYS = {"name", "states", "initial", "marked", "events", "transitions"}


def from_json(data: Mapping[str, Any] | str, source: str = "<json>") -> Automaton:
    """Rebuild an automaton from :func:`to_json` output (a dict, or its JSON text). States
    come back as the strings ``to_json`` wrote (``str(state)``); malformed data raises
    :class:`SupervisorError` naming the key path."""

    def fail(path: str, message: str) -> SupervisorError:
        return SupervisorError(f"{source}: {path}: {message}")

    if isinstance(data, str):
        try:
            data = json.loads(data)
        except json.JSONDecodeError as exc:
            raise SupervisorError(f"{source}: not JSON: {exc}") from None
    if not isinstance(data, Mapping):
        raise fail("(top level)", f"expected an object, got {type(data).__name__}")
    extra = set(data) - _JSON_KEYS
    if extra:
        key = sorted(extra)[0]
        raise fail(key, f"unknown key{did_you_mean(key, _JSON_KEYS)}")
    for key in ("states", "events", "transitions"):
        if key not in data:
            raise fail(key, "missing")
    name = data.get("name", "")
    if not isinstance(name, str):
        raise fail("name", f"expected a string, got {name!r}")
    a = Automaton(name)
    if not isinstance(data["states"], list):
        raise fail("states", "expected a list")
    for i, state in enumerate(data["states"]):
        if not isinstance(state, str):
            raise fail(f"states[{i}]", f"expected a string, got {state!r}")
        if state in a:
            raise fail(f"states[{i}]", f"duplicate state {state!r}")
        a.add_state(state)
    if not isinstance(data["events"], list):
        raise fail("events", "expected a list")
    for i, event in enumerate(data["events"]):
        if (
            not isinstance(event, Mapping)
            or set(event) != {"name", "controllable"}
            or not isinstance(event["name"], str)
            or not isinstance(event["controllable"], bool)
        ):
            expected = '{"name": str, "controllable": bool}'
            raise fail(f"events[{i}]", f"expected {expected}, got {event!r}")
        if event["name"] in a.events:
            raise fail(f"events[{i}]", f"duplicate event {event['name']!r}")
        a.add_event(event["name"], event["controllable"])

    def state_at(path: str, value: Any) -> str:
        if not isinstance(value, str):  # states come back as the strings to_json wrote
            raise fail(path, f"expected a state name (a string), got {value!r}")
        if value not in a:
            hint = did_you_mean(str(value), map(str, a.states))
            raise fail(path, f"unknown state {value!r}{hint}")
        return value

    if not isinstance(data["transitions"], list):
        raise fail("transitions", "expected a list")
    for i, triple in enumerate(data["transitions"]):
        if not isinstance(triple, list) or len(triple) != 3:
            raise fail(f"transitions[{i}]", f"expected [source, event, target], got {triple!r}")
        src = state_at(f"transitions[{i}][0]", triple[0])
        dst = state_at(f"transitions[{i}][2]", triple[2])
        if not isinstance(triple[1], str):
            raise fail(f"transitions[{i}][1]", f"expected an event name, got {triple[1]!r}")
        try:
            a.add_transition(src, triple[1], dst)
        except SupervisorError as exc:
            raise fail(f"transitions[{i}]", str(exc)) from None
    initial = data.get("initial")
    if initial is not None:
        a.set_initial(state_at("initial", initial))
    marked = data.get("marked", [])
    if not isinstance(marked, list):
        raise fail("marked", "expected a list")
    for i, state in enumerate(marked):
        a.set_marked(state_at(f"marked[{i}]", state))
    return a
