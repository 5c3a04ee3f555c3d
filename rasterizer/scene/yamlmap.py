"""Scene files as YAML: checked reading, safe parsing, the key-path -> line map, located errors.

Reading: a regular file of at most MAX_SCENE_BYTES (files.read_checked), UTF-8. Parsing:
yaml.CSafeLoader (yaml.SafeLoader without libyaml) only, so no Python objects can be built.
Aliases cannot expand: the event stream is first scanned for nesting depth and alias uses (a
deeply nested document would crash libyaml's composer), then the composed node graph, in which an
alias is a shared node, is measured once per node for its expanded size. The line map records
each node where it is written (an alias is not walked again), so every key path of the document
has a line and an error inside an aliased value points at the alias' key.

`Ctx` turns a key path into a located SceneError: ``file:line: key.path: message``, or
``key.path: message (from --set ...)`` for values an override set.
"""
from __future__ import annotations

import os
import re
import stat

import yaml

from rasterizer.core.errors import SceneError
from rasterizer.core.files import BadFile, is_pipe, read_checked, read_pipe, read_pipe_path, size_text
from rasterizer.core.limits import MAX_SCENE_BYTES, MAX_YAML_ALIASES, MAX_YAML_DEPTH, MAX_YAML_NODES

__all__ = ["Ctx", "fmt_path", "parse_yaml", "read_scene_file"]

_BASE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)   # libyaml: same constructors, ~10x faster


class _Loader(_BASE_LOADER):
    """The safe loader that also reads YAML 1.2 floats: PyYAML follows YAML 1.1, whose floats
    need a dot, so `1e-5` and `1E3` were strings. Implicit resolvers are Python-side also with
    libyaml, so one more resolver (exponent required; dotted forms are YAML 1.1's already) is
    enough; the value is built by the same float constructor."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))
_LOADER = _Loader
_STR = "tag:yaml.org,2002:str"
_MERGE = "tag:yaml.org,2002:merge"


def fmt_path(path) -> str:
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


class Ctx:
    """Where things came from: file name, key path -> line, and paths set by --set overrides."""

    def __init__(self, file, lines):
        self.file = file
        self.lines = lines
        self.tags: dict = {}

    def err(self, path, message) -> SceneError:
        path = tuple(path)
        line = None
        for k in range(len(path), -1, -1):
            p = path[:k]
            if p in self.tags:
                return SceneError(f"{message} (from --set {self.tags[p]})", key=fmt_path(path) or None)
            if p in self.lines:
                line = self.lines[p]
                break
        return SceneError(message, file=self.file, line=line, key=fmt_path(path) or None)


def read_scene_file(path, name: str) -> str:
    """The text of a scene file (regular file, <= MAX_SCENE_BYTES, UTF-8) or SceneError.
    "-" is standard input; a FIFO or pipe (a process substitution, `raster render <(gen)`) is
    read to its end within the same limit, waiting at most RASTER_PIPE_TIMEOUT seconds for
    data (files.read_pipe), so a FIFO without a writer fails instead of hanging."""
    try:
        if str(path) == "-":
            data = _read_stdin()
        elif is_pipe(path):
            data = read_pipe_path(path, MAX_SCENE_BYTES, "scene")
        else:
            data = read_checked(path, MAX_SCENE_BYTES, "scene")
    except BadFile as e:
        msg = e.message
        if msg.startswith("is a directory"):
            msg = "is a directory, not a scene file"
        raise SceneError(msg, file=name) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(f"scene file is not UTF-8 text ({exc.reason})", file=name) from None


def _read_stdin() -> bytes:
    import sys
    stream = getattr(sys.stdin, "buffer", None)
    try:
        fd = sys.stdin.fileno()
    except (AttributeError, OSError, ValueError):
        fd = None
    if fd is None:                      # a replaced stdin (tests, notebooks): read it, capped
        data = (stream or sys.stdin).read(MAX_SCENE_BYTES + 1)
        data = data.encode("utf-8") if isinstance(data, str) else data
    elif os.isatty(fd):
        raise BadFile("is a terminal: pipe a scene in (cat scene.yaml | raster render -) or "
                      "give a scene file")
    else:
        st = os.fstat(fd)
        if stat.S_ISREG(st.st_mode):    # `raster render - < scene.yaml`
            data = os.read(fd, MAX_SCENE_BYTES + 1) if st.st_size <= MAX_SCENE_BYTES else \
                b"x" * (MAX_SCENE_BYTES + 1)
        else:
            data = read_pipe(fd, MAX_SCENE_BYTES, "scene")
    if len(data) > MAX_SCENE_BYTES:
        raise BadFile(f"is over {size_text(MAX_SCENE_BYTES)}; scene files are read only up to "
                      f"{size_text(MAX_SCENE_BYTES)}")
    return data


# ----------------------------------------------------------------------------- caps

def _scan_events(text: str, file: str):
    """Reject documents nested deeper than MAX_YAML_DEPTH or using more than MAX_YAML_ALIASES
    aliases, from the event stream (nothing is composed yet)."""
    depth = aliases = 0
    parser = _LOADER(text)
    try:
        while parser.check_event():
            ev = parser.get_event()
            if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    raise SceneError(f"nesting deeper than {MAX_YAML_DEPTH} levels", file=file,
                                     line=ev.start_mark.line + 1)
            elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
            elif isinstance(ev, yaml.AliasEvent):
                aliases += 1
                if aliases > MAX_YAML_ALIASES:
                    raise SceneError(f"more than {MAX_YAML_ALIASES} aliases", file=file,
                                     line=ev.start_mark.line + 1)
    except yaml.MarkedYAMLError as exc:
        # libyaml >= 0.2.6 has a nesting limit of its own (1000), reached while scanning ahead
        # of the event our own limit would stop at: the same error, our words
        if "maximum nesting depth" not in str(exc.problem):
            raise
        mark = exc.problem_mark or exc.context_mark
        raise SceneError(f"nesting deeper than {MAX_YAML_DEPTH} levels", file=file,
                         line=None if mark is None else mark.line + 1) from None
    finally:
        parser.dispose()


def _measure(root, file: str):
    """Expanded size and height of the node graph, each node measured once (memoised); rejects
    recursive aliases and documents that would expand past MAX_YAML_NODES or MAX_YAML_DEPTH."""
    memo: dict = {}
    active: set = set()

    def size(node, depth):
        nid = id(node)
        if nid in active:
            raise SceneError("recursive alias (a value that contains itself)", file=file,
                             line=node.start_mark.line + 1)
        if nid in memo:
            n, h = memo[nid]
        else:
            active.add(nid)
            if isinstance(node, yaml.MappingNode):
                kids = [x for pair in node.value for x in pair]
            elif isinstance(node, yaml.SequenceNode):
                kids = node.value
            else:
                kids = ()
            n, h = 1, 0
            for c in kids:
                cn, ch = size(c, depth + 1)
                n += cn
                h = max(h, ch + 1)
                if n > MAX_YAML_NODES:
                    raise SceneError(f"the document expands to more than {MAX_YAML_NODES} values "
                                     f"(aliases of aliases?)", file=file, line=node.start_mark.line + 1)
            active.discard(nid)
            memo[nid] = (n, h)
        if depth + h > MAX_YAML_DEPTH:
            raise SceneError(f"nesting deeper than {MAX_YAML_DEPTH} levels (through aliases)",
                             file=file, line=node.start_mark.line + 1)
        return n, h

    size(root, 0)


# ----------------------------------------------------------------------------- line map

def _scalar_key(knode):
    """The constructed Python value of a scalar key node (so `1:` gives 1, like safe_load)."""
    if knode.tag == _STR:
        return knode.value
    try:
        return yaml.safe_load(yaml.serialize(knode))
    except (yaml.YAMLError, ValueError):
        return knode.value


def _walk(node, path, lines, file, walked):
    if id(node) in walked:          # an alias: its keys were recorded where it is written
        return
    walked.add(id(node))
    if isinstance(node, yaml.MappingNode):
        seen = set()
        merged = []
        for knode, vnode in node.value:
            if knode.tag == _MERGE:
                merged.append(vnode)
                continue
            if not isinstance(knode, yaml.ScalarNode):
                continue
            key = _scalar_key(knode)
            if key in seen:
                raise SceneError(f'duplicate key "{key}"', file=file, line=knode.start_mark.line + 1,
                                 key=fmt_path(path + (key,)))
            seen.add(key)
            lines[path + (key,)] = knode.start_mark.line + 1
            _walk(vnode, path + (key,), lines, file, walked)
        for vnode in merged:
            for m in (vnode.value if isinstance(vnode, yaml.SequenceNode) else [vnode]):
                if not isinstance(m, yaml.MappingNode):
                    continue
                if id(m) in walked:     # merged through an alias: its keys, not their contents
                    for knode, _ in m.value:
                        if isinstance(knode, yaml.ScalarNode) and knode.tag != _MERGE:
                            lines.setdefault(path + (_scalar_key(knode),), knode.start_mark.line + 1)
                    continue
                sub: dict = {}
                _walk(m, path, sub, file, walked)
                for k, v in sub.items():
                    lines.setdefault(k, v)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[path + (i,)] = item.start_mark.line + 1
            _walk(item, path + (i,), lines, file, walked)


def parse_yaml(text: str, file: str):
    """-> (data, {key path: line}) of one YAML document; SceneError for invalid or hostile YAML."""
    if len(text) > MAX_SCENE_BYTES:
        raise SceneError(f"is {size_text(len(text))}; scene files are read only up to "
                         f"{size_text(MAX_SCENE_BYTES)}", file=file)
    try:
        _scan_events(text, file)
        loader = _LOADER(text)
        try:
            node = loader.get_single_node()
            lines: dict = {}
            if node is not None:
                _measure(node, file)
                _walk(node, (), lines, file, set())
                data = loader.construct_document(node)
            else:
                data = None
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        what = " ".join(str(x) for x in (exc.context, exc.problem) if x)
        raise SceneError(f"invalid YAML: {what or exc}", file=file,
                         line=None if mark is None else mark.line + 1) from None
    except yaml.YAMLError as exc:
        raise SceneError(f"invalid YAML: {exc}", file=file) from None
    except (ValueError, OverflowError, RecursionError) as exc:
        msg = str(exc)
        if "integer string conversion" in msg:      # Python refuses int() of > 4300 digits
            msg = "a number with more than 4300 digits"
        raise SceneError(f"invalid YAML: {msg[:200]}", file=file) from None
    return data, lines
