"""Launch descriptions: the YAML launch file, as data, checked before anything starts.

A launch file (``launch/demo.yaml`` is an example; the format is documented in
``docs/launch.md``)::

    arguments:
      - {name: rate_hz, default: 10, description: "publish rate (Hz)"}
      - {name: robot, description: "no default: must be given as robot:=NAME"}
    namespace: ""                 # optional prefix of every node below (and its topics)
    nodes:
      - name: counter
        type: demo_counter        # key of cambio.nodes.NODE_TYPES, or "package.module:Class"
        parameters: {rate_hz: $(arg rate_hz)}
        respawn: {delay_s: 1.0, max_retries: 3}   # optional; max_retries null = no limit
        required: false           # optional: when it ends for good, the graph shuts down
        on_config_error: shutdown # optional: shutdown (default) or continue, for exit status 2
        remap: {/demo/count: /demo/ticks}         # optional: topic as the node names it -> new
        namespace: left           # optional: nests under the file's namespace
        host: head                # optional: the machine it runs on (cambio launch --host)
        nice: 5                   # optional: its CPU priority that much below the graph's
        batch_s: 0.05             # optional: it handles what arrived at most this often (s)
    include:
      - {file: other.yaml, arguments: {x: "1"}, namespace: robot2, host: workstation}
      - {file: agent.yaml, for_each: {name: $(avatars scene)}, unless: $(arg alone)}

Names: a node's full name is its namespace (without the leading slash), a slash and its name:
``robot2/counter``. Every topic a node uses is remapped first, then prefixed with the node's
namespace: ``/demo/count`` → ``/robot2/demo/count``; a remap to ``//name`` leaves the topic
graph-wide (``{/env/scene: //env/scene}``: the one scene, seen from any namespace). Namespaces
always nest (include, file, node, in that order).

``$(arg NAME)`` is replaced in every string value of ``nodes``, ``include`` and ``namespace``;
``$(avatars NAME)`` by the list of the avatars' names of the scene argument NAME names,
``$(range NAME)`` by [0, 1, ..., N - 1] for the count N that argument NAME gives. An
include's ``for_each: {ARG: LIST}`` includes the file once per value of LIST, with argument
ARG set to it. ``if``, ``if_set`` and ``unless`` keep or leave out a node or an include.
As a whole value it becomes the argument's value itself (a YAML default keeps its type; a
command-line value stays a string, which the parameter's declaration then coerces); inside a
longer string it is interpolated as text.

``host`` labels the machine a node runs on when one file describes a graph split over several
(``cambio launch FILE --host head`` starts only those nodes); an include's ``host`` applies to
the nodes of that file that name none themselves.

Every error found is reported at once, as a :class:`LaunchError` (a
:class:`~cambio.configuration.ConfigurationError`) whose lines name the file, the key path
(``nodes[2].respawn.delay_s``) and what was expected; the file's shapes are checked with the
:class:`~cambio.configuration.Checker` every configuration file shares.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Hashable, Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from cambio.configuration import Checker, ConfigurationError, Problem, describe, suggest
from cambio.nodes import resolve_node_class
from cambio.runtime.node import MAX_BATCH_S, Node
from cambio.runtime.params import ParamError, resolve_params
from cambio.yamlfile import Loader, load_text, yaml_error_line

PACKAGE = "cambio.launch"
NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
TOPIC_RE = re.compile(r"/?(/[A-Za-z0-9_]+)+")  # //x: graph-wide, outside the namespace
SUBST_RE = re.compile(r"\$\(([^()]*)\)")
SUBSTITUTIONS = ("arg", "avatars", "range")
"""``$(arg NAME)``: an argument's value; ``$(avatars NAME)``: the names of the avatars of the
scene argument NAME names (a list); ``$(range NAME)``: 0, 1, ... up to the count argument NAME
gives, less one (a list)."""

FILE_KEYS = ("arguments", "namespace", "nodes", "include")
NODE_KEYS = ("name", "type", "parameters", "respawn", "required", "on_config_error", "remap",
             "namespace", "host", "if", "if_set", "unless", "nice", "batch_s")
ON_CONFIG_ERROR = ("shutdown", "continue")
"""What the graph does when a node exits with status 2 (its configuration is wrong): shut down,
or carry on without it."""
ARGUMENT_KEYS = ("name", "default", "description")
RESPAWN_KEYS = ("delay_s", "max_retries")
MAX_RESPAWN_DELAY_S = 3600.0
MAX_NICE = 19
"""The most a node's CPU priority can be lowered (``nice``, as nice(1) takes it)."""
INCLUDE_KEYS = ("file", "arguments", "namespace", "host", "if", "if_set", "unless", "for_each")
VALUE_TYPES = (str, int, float, bool, list)


# ---------------------------------------------------------------------------- data
class LaunchError(ConfigurationError):
    """A launch that cannot go ahead; ``problems`` lists every fault found in the files."""


@dataclasses.dataclass(frozen=True)
class Argument:
    """A launch argument, set on the command line as ``name:=value``."""

    name: str
    default: Any = None
    description: str = ""
    required: bool = False  # True when the file gives no default


@dataclasses.dataclass(frozen=True)
class Respawn:
    """Restart a node ``delay_s`` seconds after it exits, at most ``max_retries`` times
    (None: no limit)."""

    delay_s: float = 1.0
    max_retries: int | None = None


@dataclasses.dataclass(frozen=True)
class NodeDescription:
    """One node to run as its own process. ``parameters`` holds the launch file's values,
    already coerced to their declared types; ``origin`` says where it was declared."""

    name: str
    type: str
    namespace: str = ""
    parameters: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    respawn: Respawn | None = None
    required: bool = False
    remap: Mapping[str, str] = dataclasses.field(default_factory=dict)
    origin: str = ""
    on_config_error: str = "shutdown"
    host: str = ""
    nice: int = 0
    """How much lower than the graph's the node's CPU priority is (0 to :data:`MAX_NICE`)."""
    batch_s: float = 0.0
    """How long the node lets messages gather before it handles them (s; :attr:`Node.batch_s`)."""

    @property
    def full_name(self) -> str:
        """The name the node has in the graph: ``ns/sub/name`` (or just ``name``)."""
        return f"{self.namespace.strip('/')}/{self.name}" if self.namespace else self.name

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.full_name, "type": self.type}
        if self.namespace:
            out["namespace"] = self.namespace
        out["parameters"] = dict(self.parameters)
        if self.respawn:
            out["respawn"] = dataclasses.asdict(self.respawn)
        out["required"] = self.required
        out["on_config_error"] = self.on_config_error
        if self.nice:
            out["nice"] = self.nice
        if self.batch_s:
            out["batch_s"] = self.batch_s
        if self.remap:
            out["remap"] = dict(self.remap)
        if self.host:
            out["host"] = self.host
        out["from"] = self.origin
        return out


@dataclasses.dataclass(frozen=True)
class LaunchDescription:
    """A whole graph: every node of the file and of its includes, arguments resolved."""

    file: str
    arguments: tuple[Argument, ...]
    values: Mapping[str, Any]
    nodes: tuple[NodeDescription, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"file": self.file, "arguments": dict(self.values),
                "nodes": [n.to_dict() for n in self.nodes]}


# ---------------------------------------------------------------------------- public API
def find_launch_file(name: str | Path, base: Path | None = None) -> Path:
    """The launch file ``name``: a path (relative to ``base``, default the working
    directory), else a packaged launch file by bare name (``demo`` or ``demo.yaml``)."""
    path = Path(name)
    candidate = (base / path) if base is not None and not path.is_absolute() else path
    if candidate.is_file():
        return candidate.resolve()
    if len(path.parts) == 1:
        packaged = package_dir() / (path.name if path.suffix else f"{path.name}.yaml")
        if packaged.is_file():
            return packaged.resolve()
    raise FileNotFoundError(f"no launch file {str(name)!r} (looked for {candidate} and among the "
                            f"packaged launch files: {', '.join(packaged_launch_files())})")


def package_dir() -> Path:
    """The folder of the packaged launch files (``cambio.launch``)."""
    return Path(str(resources.files(PACKAGE)))


def packaged_launch_files() -> list[str]:
    """Bare names of the packaged launch files (those with a ``nodes`` or ``include`` key)."""
    names = []
    for path in sorted(package_dir().glob("*.yaml")):
        try:
            doc = load_text(path.read_text())
        except (OSError, yaml.YAMLError):
            continue
        if isinstance(doc, dict) and ("nodes" in doc or "include" in doc):
            names.append(path.stem)
    return names


def load_launch(file: str | Path, overrides: Mapping[str, str] | None = None) -> LaunchDescription:
    """Read, check and resolve ``file`` with the command-line ``name:=value`` ``overrides``;
    raises :class:`LaunchError` listing every problem found (nothing has started yet)."""
    try:
        path = find_launch_file(file)
    except FileNotFoundError as exc:
        raise LaunchError(str(exc)) from None
    loader = _Loader()
    arguments, values = loader.load(path, dict(overrides or {}), namespace="", stack=(),
                                    origin=None, host="")
    loader.check_unique_names()
    if loader.problems:
        raise LaunchError(loader.problems)
    return LaunchDescription(_display(path), tuple(arguments), values, tuple(loader.nodes))


def select_nodes(description: LaunchDescription, names: Iterable[str] = (),
                 host: str | None = None) -> LaunchDescription:
    """The part of ``description`` to start on this machine: the nodes named (full names) and
    those whose ``host`` is ``host``; everything when neither is given. Raises
    :class:`LaunchError` for a name or host the description does not have."""
    names = list(names)
    if not names and host is None:
        return description
    known = {n.full_name for n in description.nodes}
    hosts = {n.host for n in description.nodes if n.host}
    problems = [Problem(description.file, "", f"no node {name!r} to start; nodes: "
                        f"{_names(known)}{suggest(name, known)}") for name in names
                if name not in known]
    if host is not None and host not in hosts:
        problems.append(Problem(description.file, "", f"no node has host {host!r}; hosts: "
                                f"{_names(hosts)}{suggest(host, hosts)}"))
    if problems:
        raise LaunchError(problems)
    nodes = tuple(n for n in description.nodes if n.full_name in names or
                  (host is not None and n.host == host))
    return dataclasses.replace(description, nodes=nodes)


def launch_arguments(file: str | Path) -> tuple[Argument, ...]:
    """The arguments ``file`` declares (for help texts); raises :class:`LaunchError`."""
    try:
        path = find_launch_file(file)
    except FileNotFoundError as exc:
        raise LaunchError(str(exc)) from None
    loader = _Loader()
    doc = loader.read(path)
    arguments = loader.arguments(_display(path), doc.get("arguments") if doc else None)
    if loader.problems:
        raise LaunchError(loader.problems)
    return tuple(arguments)


# ---------------------------------------------------------------------------- loading
class _StrictLoader(Loader):
    """SafeLoader that rejects a key given twice in one mapping."""


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict:
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        if isinstance(key, Hashable) and key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"key {key!r} is given twice", key_node.start_mark)
        seen.add(key)
    return loader.construct_mapping(node)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _display(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


@dataclasses.dataclass(frozen=True)
class _Origin:
    """Where an included file's arguments come from: ``file``'s ``include[i]`` entry."""

    file: str
    key: str


class _Loader:
    """Walks a launch file and its includes, collecting nodes and problems."""

    def __init__(self) -> None:
        self.problems: list[Problem] = []
        self.nodes: list[NodeDescription] = []
        self.substituted: dict[tuple[str, str], list[str]] = {}  # (file, key) -> argument names

    def check(self, file: str) -> _FileChecker:
        """The checker of ``file``, reporting into this loader's problems."""
        return _FileChecker(file, self)

    def report(self, file: str, key: str, message: str) -> None:
        self.check(file).report(key, message)

    # -- one file
    def read(self, path: Path) -> dict | None:
        file = _display(path)
        try:
            doc = yaml.load(path.read_text(), Loader=_StrictLoader)
        except OSError as exc:
            self.report(file, "", f"cannot read the file ({exc.strerror})")
            return None
        except UnicodeDecodeError as exc:
            self.report(file, "", yaml_error_line(exc))
            return None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f"line {mark.line + 1}" if mark is not None else ""
            self.report(file, where, f"not valid YAML: {getattr(exc, 'problem', None) or exc}")
            return None
        if not isinstance(doc, dict):
            self.report(file, "", "expected a mapping with the keys "
                        f"{', '.join(FILE_KEYS)}; got {describe(doc)}")
            return None
        self.unknown_keys(file, "", doc, FILE_KEYS)
        return doc

    def load(self, path: Path, given: dict[str, Any], namespace: str, stack: tuple[Path, ...],
             origin: _Origin | None, host: str) -> tuple[list[Argument], dict[str, Any]]:
        file = _display(path)
        doc = self.read(path)
        if doc is None:
            return [], {}
        arguments = self.arguments(file, doc.get("arguments"))
        values = self.bind(file, arguments, given, origin)
        if len(values) < len(arguments):
            return arguments, values  # missing arguments: the rest would only echo that
        subst = _Substituter(self, file, values)
        own_ns = self.namespace(file, "namespace", subst.apply(doc.get("namespace", ""), "namespace"))
        namespace = _join(namespace, own_ns)
        for i, entry in enumerate(self.sequence(file, "nodes", doc.get("nodes"))):
            node = self.node(file, f"nodes[{i}]", subst.apply(entry, f"nodes[{i}]"), namespace,
                             host)
            if node is not None:
                self.nodes.append(node)
        for i, entry in enumerate(self.sequence(file, "include", doc.get("include"))):
            key = f"include[{i}]"
            self.include(path, key, subst.apply(entry, key), namespace, (*stack, path), host)
        return arguments, values

    def arguments(self, file: str, raw: Any) -> list[Argument]:
        out: list[Argument] = []
        for i, entry in enumerate(self.sequence(file, "arguments", raw)):
            key = f"arguments[{i}]"
            if not self.mapping(file, key, entry, ARGUMENT_KEYS, required=("name",)):
                continue
            name = self.name(file, f"{key}.name", entry["name"])
            description = entry.get("description", "")
            if not isinstance(description, str):
                self.report(file, f"{key}.description", f"expected a string, got {describe(description)}")
            has_default = "default" in entry
            default = entry.get("default")
            if has_default and not isinstance(default, VALUE_TYPES):
                self.report(file, f"{key}.default", "expected a string, number, bool or list "
                            f"(leave the key out to make the argument required), got {describe(default)}")
            if name is None:
                continue
            if any(a.name == name for a in out):
                self.report(file, f"{key}.name", f"argument {name!r} is declared twice")
                continue
            out.append(Argument(name, default, str(description), required=not has_default))
        return out

    def bind(self, file: str, arguments: list[Argument], given: dict[str, Any],
             origin: _Origin | None) -> dict[str, Any]:
        """Argument values: given ones over defaults; unknown or missing ones reported."""
        declared = {a.name: a for a in arguments}
        for name in given:
            if name not in declared:
                what = (f"no argument {name!r} (given on the command line)" if origin is None
                        else f"{file} has no argument {name!r}")
                self.report(*self._given_at(file, origin, name), f"{what}; declared: "
                            f"{_names(declared)}{suggest(name, declared)}")
        values = {}
        for i, arg in enumerate(arguments):
            if arg.name in given:
                values[arg.name] = given[arg.name]
            elif not arg.required:
                values[arg.name] = arg.default
            elif origin is None:
                self.report(file, f"arguments[{i}]", f"argument {arg.name!r} has no default: "
                            f"give it on the command line as {arg.name}:=VALUE")
            else:
                self.report(origin.file, f"{origin.key}.arguments", f"missing argument "
                            f"{arg.name!r} of {file} (it has no default)")
        return values

    @staticmethod
    def _given_at(file: str, origin: _Origin | None, name: str) -> tuple[str, str]:
        return (file, "arguments") if origin is None else (origin.file, f"{origin.key}.arguments.{name}")

    def node(self, file: str, key: str, entry: Any, namespace: str,
             host: str) -> NodeDescription | None:
        if not self.mapping(file, key, entry, NODE_KEYS, required=("name", "type")):
            return None
        if not self.condition(file, key, entry):
            return None
        name = self.name(file, f"{key}.name", entry["name"])
        node_type = entry["type"]
        params = self.parameters(file, key, node_type, entry.get("parameters", {}))
        respawn = self.respawn(file, f"{key}.respawn", entry.get("respawn"))
        required = _scalar(entry.get("required", False))
        if not isinstance(required, bool):
            self.report(file, f"{key}.required", f"expected true or false, got {required!r}")
        on_config_error = _scalar(entry.get("on_config_error", "shutdown"))
        if on_config_error not in ON_CONFIG_ERROR:
            self.report(file, f"{key}.on_config_error",
                        f"expected one of {', '.join(ON_CONFIG_ERROR)}, got {on_config_error!r}")
        remap = self.remap(file, f"{key}.remap", entry.get("remap", {}))
        own_ns = self.namespace(file, f"{key}.namespace", entry.get("namespace", ""))
        own_host = self.host(file, f"{key}.host", entry.get("host"))
        nice = _scalar(entry.get("nice", 0))
        if not _is_int(nice) or not 0 <= nice <= MAX_NICE:
            self.report(file, f"{key}.nice", f"expected an integer from 0 to {MAX_NICE} (how "
                        f"much lower the node's CPU priority is), got {nice!r}")
            return None
        batch_s = _scalar(entry.get("batch_s", 0.0))
        if not _is_number(batch_s) or not 0.0 <= batch_s <= MAX_BATCH_S:
            self.report(file, f"{key}.batch_s", f"expected seconds from 0 to {MAX_BATCH_S:g} "
                        f"(how long the node lets messages gather), got {batch_s!r}")
            return None
        if (name is None or params is None or remap is None or not isinstance(required, bool)
                or on_config_error not in ON_CONFIG_ERROR):
            return None
        return NodeDescription(name, node_type, _join(namespace, own_ns), params, respawn,
                               required, remap, origin=f"{file} {key}",
                               on_config_error=on_config_error, host=own_host or host,
                               nice=nice, batch_s=float(batch_s))

    def parameters(self, file: str, key: str, node_type: Any, raw: Any) -> dict[str, Any] | None:
        if not isinstance(node_type, str) or not node_type:
            self.report(file, f"{key}.type", f"expected a node type name, got {describe(node_type)}")
            return None
        try:
            cls = resolve_node_class(node_type)
        except Exception as exc:  # a node module that fails to import is reported, not raised
            self.report(file, f"{key}.type", str(exc))
            return None
        if not (isinstance(cls, type) and issubclass(cls, Node)):
            self.report(file, f"{key}.type", f"{node_type!r} names {cls!r}, which is not a "
                        "cambio.runtime.Node")
            return None
        if not isinstance(raw, dict):
            self.report(file, f"{key}.parameters", f"expected a mapping name -> value, got {describe(raw)}")
            return None
        declared = getattr(cls, "PARAMS", ())
        out = {}
        for name, value in raw.items():
            try:
                out[name] = resolve_params(declared, {name: value})[name]
            except ParamError as exc:
                self.report(file, f"{key}.parameters.{name}", f"{exc} (node type {node_type!r})")
        return out if len(out) == len(raw) else None

    def respawn(self, file: str, key: str, raw: Any) -> Respawn | None:
        if raw is None:
            return None
        if not self.mapping(file, key, raw, RESPAWN_KEYS):
            return None
        delay = _scalar(raw.get("delay_s", Respawn.delay_s))
        retries = _scalar(raw.get("max_retries"))
        ok = True
        if not _is_number(delay) or not 0 <= delay <= MAX_RESPAWN_DELAY_S or not math.isfinite(
                delay):
            self.report(file, f"{key}.delay_s", "expected a number of seconds in "
                        f"[0, {MAX_RESPAWN_DELAY_S:g}], got {delay!r}")
            ok = False
        if retries is not None and (not _is_int(retries) or retries < 0):
            self.report(file, f"{key}.max_retries",
                        f"expected an integer >= 0 (or null for no limit), got {retries!r}")
            ok = False
        return Respawn(float(delay), retries) if ok else None

    def remap(self, file: str, key: str, raw: Any) -> dict[str, str] | None:
        if not isinstance(raw, dict):
            self.report(file, key, f"expected a mapping topic -> topic, got {describe(raw)}")
            return None
        ok = True
        for src, dst in raw.items():
            for what, topic in (("key", src), ("value", dst)):
                if not isinstance(topic, str) or not TOPIC_RE.fullmatch(topic):
                    self.report(file, f"{key}.{src}", f"expected a topic name like "
                                f"/demo/count as the {what}, got {topic!r}")
                    ok = False
        return dict(raw) if ok else None

    def include(self, parent: Path, key: str, entry: Any, namespace: str,
                stack: tuple[Path, ...], host: str) -> None:
        file = _display(parent)
        if not self.mapping(file, key, entry, INCLUDE_KEYS, required=("file",)):
            return
        if not self.condition(file, key, entry):
            return
        target = entry["file"]
        if not isinstance(target, str) or not target:
            self.report(file, f"{key}.file", f"expected a launch file name, got {describe(target)}")
            return
        try:
            path = find_launch_file(target, base=parent.parent)
        except FileNotFoundError as exc:
            self.report(file, f"{key}.file", str(exc))
            return
        if path in stack:
            chain = " -> ".join(_display(p) for p in (*stack, path))
            self.report(file, f"{key}.file", f"include cycle: {chain}")
            return
        given = entry.get("arguments", {})
        if not isinstance(given, dict):
            self.report(file, f"{key}.arguments", f"expected a mapping name -> value, got {describe(given)}")
            return
        own_ns = self.namespace(file, f"{key}.namespace", entry.get("namespace", ""))
        own_host = self.host(file, f"{key}.host", entry.get("host"))
        for each in self.for_each(file, key, entry):
            self.load(path, {**given, **each}, _join(namespace, own_ns), stack,
                      _Origin(file, key), own_host or host)

    def for_each(self, file: str, key: str, entry: dict) -> list[dict[str, Any]]:
        """An include's ``for_each: {ARG: [v1, v2, ...]}``: the arguments of each copy of the
        included file (ARG = v1, then v2, ...); one copy with none when the key is absent. The
        list may be a string that spells one (``$(arg names)`` given as ``names:="[a, b]"``)."""
        if "for_each" not in entry:
            return [{}]
        raw = entry["for_each"]
        if not isinstance(raw, dict) or len(raw) != 1:
            self.report(file, f"{key}.for_each", "expected one argument and its values, as "
                        f"{{name: [value, ...]}}, got {describe(raw)}")
            return []
        ((name, values),) = raw.items()
        values = _scalar(values)
        if not isinstance(values, list) or not all(isinstance(v, str | int | float)
                                                   for v in values):
            self.report(file, f"{key}.for_each.{name}", "expected a list of values, got "
                        f"{describe(values)}")
            return []
        return [{name: v} for v in values]

    def condition(self, file: str, key: str, entry: dict) -> bool:
        """An entry's ``if``: true (the default) keeps it, false leaves it out; anything else
        is reported (and leaves it out). ``if_set``: kept only when the value (typically an
        optional file argument, ``$(arg record)``) is not empty. ``unless``: ``if``'s opposite,
        true leaves it out."""
        value = _scalar(entry.get("if", True))
        if not isinstance(value, bool):
            self.report(file, f"{key}.if", f"expected true or false, got {value!r}")
            return False
        if "if_set" in entry:
            given = entry["if_set"]
            if given is not None and not isinstance(given, str | int | float):
                self.report(file, f"{key}.if_set", f"expected a value, got {describe(given)}")
                return False
            value = value and given not in (None, "")
        unless = _scalar(entry.get("unless", False))
        if not isinstance(unless, bool):
            self.report(file, f"{key}.unless", f"expected true or false, got {unless!r}")
            return False
        return value and not unless

    def check_unique_names(self) -> None:
        first: dict[str, NodeDescription] = {}
        for node in self.nodes:
            if node.full_name in first:
                file, _, key = node.origin.rpartition(" ")
                self.report(file, f"{key}.name", f"duplicate node name {node.full_name!r} "
                            f"(also {first[node.full_name].origin}); give it another name or "
                            "a namespace")
            else:
                first[node.full_name] = node

    # -- shapes
    def sequence(self, file: str, key: str, raw: Any) -> list:
        return self.check(file).sequence(key, raw)

    def mapping(self, file: str, key: str, raw: Any, allowed: tuple[str, ...],
                required: tuple[str, ...] = ()) -> bool:
        return self.check(file).mapping(key, raw, allowed, required)

    def unknown_keys(self, file: str, key: str, raw: dict, allowed: tuple[str, ...]) -> bool:
        return self.check(file).unknown_keys(key, raw, allowed)

    def name(self, file: str, key: str, raw: Any) -> str | None:
        if isinstance(raw, str) and NAME_RE.fullmatch(raw):
            return raw
        self.report(file, key, "expected a name of letters, digits and '_' starting with a "
                    f"letter, got {raw!r}")
        return None

    def host(self, file: str, key: str, raw: Any) -> str:
        """A machine label (a name) or "" for none; reports a malformed one."""
        if raw is None or raw == "":
            return ""
        return self.name(file, key, raw) or ""

    def namespace(self, file: str, key: str, raw: Any) -> str:
        """``raw`` as ``/a/b`` ("" for none); reports a malformed one."""
        if raw is None or raw == "":
            return ""
        parts = raw.strip("/").split("/") if isinstance(raw, str) else None
        if parts is None or not all(NAME_RE.fullmatch(p) for p in parts):
            self.report(file, key, f"expected a namespace like 'robot' or 'robot/left', got {raw!r}")
            return ""
        return "/" + "/".join(parts)


class _FileChecker(Checker):
    """A launch file's checker: a problem with a substituted value says which ``$(arg ...)``
    it came from."""

    def __init__(self, file: str, loader: _Loader):
        super().__init__(file, loader.problems)
        self.substituted = loader.substituted

    def report(self, key: str, message: str) -> None:
        names = self.substituted.get((self.source, key))
        if names:
            message += f" (the value comes from {', '.join(f'$(arg {n})' for n in names)})"
        super().report(key, message)


class _Substituter:
    """Replaces ``$(arg NAME)`` in the string values of one file."""

    def __init__(self, loader: _Loader, file: str, values: Mapping[str, Any]):
        self.loader, self.file, self.values = loader, file, values

    def apply(self, value: Any, key: str) -> Any:
        if isinstance(value, dict):
            return {k: self.apply(v, f"{key}.{k}") for k, v in value.items()}
        if isinstance(value, list):
            return [self.element(v, f"{key}[{i}]") for i, v in enumerate(value)]
        if not isinstance(value, str) or "$(" not in value:
            return value
        whole = SUBST_RE.fullmatch(value)
        if whole:
            return self.lookup(whole.group(1), key, value)
        if "$(" in SUBST_RE.sub("", value):
            self.loader.report(self.file, key, f"unterminated substitution in {value!r}; "
                               "expected $(arg NAME)")
            return value
        return SUBST_RE.sub(lambda m: _text(self.lookup(m.group(1), key, value)), value)

    def element(self, value: Any, key: str) -> Any:
        """A list element; one that is a whole ``$(arg NAME)`` is read as the YAML scalar it
        spells, since no parameter declaration types a list's elements (``[$(arg side), 3]``)."""
        out = self.apply(value, key)
        return _scalar(out) if isinstance(value, str) and SUBST_RE.fullmatch(value) else out

    def lookup(self, body: str, key: str, value: str) -> Any:
        words = body.split()
        if len(words) != 2 or words[0] not in SUBSTITUTIONS:
            self.loader.report(self.file, key, f"unknown substitution $({body}) in {value!r}; "
                               "expected $(arg NAME), $(avatars NAME) or $(range NAME)")
            return ""
        kind, name = words
        if name not in self.values:
            self.loader.report(self.file, key, f"$({kind} {name}): no such argument; declared: "
                               f"{_names(self.values)}{suggest(name, self.values)}")
            return ""
        self.loader.substituted.setdefault((self.file, key), []).append(name)
        if kind == "avatars":
            return self.avatars(self.values[name], key, name)
        if kind == "range":
            count = _scalar(self.values[name])
            if not _is_int(count) or count < 0:
                self.loader.report(self.file, key, f"$(range {name}): expected a count "
                                   f"(an integer >= 0), got {count!r}")
                return []
            return list(range(count))
        return self.values[name]

    def avatars(self, scene: Any, key: str, name: str) -> list[str]:
        """The names of the avatars of the scene ``scene`` names (a file or a packaged
        scene's name; '' = the default scene)."""
        from cambio.render.scene import load_scene  # no GL: the scene file only

        try:
            return [av.name for av in load_scene(str(scene or "")).avatars]
        except ConfigurationError as exc:
            self.loader.report(self.file, key, f"$(avatars {name}): {exc}")
            return []


# ---------------------------------------------------------------------------- small helpers
def _join(namespace: str, child: str) -> str:
    return f"{namespace}{child}" if child else namespace


def _scalar(value: Any) -> Any:
    """A substituted string (``"true"``, ``"1.5"``) read as the YAML scalar it spells."""
    if isinstance(value, str) and value.strip():
        try:
            return load_text(value)
        except yaml.YAMLError:
            return value
    return value


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _text(value: Any) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else str(value)


def _names(names: Iterable[str]) -> str:
    return ", ".join(sorted(names)) or "(none)"
