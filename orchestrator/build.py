"""`orchestrator build`: every pythonfmu block in blocks/ becomes a reproducible fmus/<Name>.fmu.

A block is a `blocks/*.py` script declaring `class Name(Fmi2Slave):`. It is bundled with the sibling
modules it imports (followed through the ast, transitively) and `requirements.txt`. pythonfmu writes
a random GUID and a timestamp; here the GUID is a hash of everything that goes into the FMU and the
archive is rewritten with sorted entries and fixed dates, so the same sources give the same bytes
and the GUID tells whether an existing FMU is up to date. A block class may declare
`direct_feedthrough = {output: (input, ...)}` (outputs not listed depend on no input); it becomes the
outputs' `dependencies` in modelDescription.xml, which pythonfmu cannot write itself.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import pythonfmu

from .errors import BuildError, UserError

PROJECT_ROOT = Path(__file__).resolve().parent.parent
BUILD_OPTIONS = ("--handle-state", "--serialize-state", "--no-external-tool")
RECIPE = "5"  # change when the archive normalisation below changes: every FMU becomes stale
REQUIREMENTS = "requirements.txt"
ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # the earliest date a zip entry can hold
# pythonfmu's binary finds the slave class with this pattern (PySlaveInstance.cpp, findClassName)
SLAVE_DECLARATION = re.compile(r"^class (\w+)\(\s*Fmi2Slave\s*\)\s*:", re.MULTILINE)
GUID_ATTRIBUTE = re.compile(rb'guid="[^"]*"')
DATE_ATTRIBUTE = re.compile(rb' generationDateAndTime="[^"]*"')
# pythonfmu omits `dependencies`, which FMI 2.0 reads as "depends on every input" (so any feedback
# loop would be algebraic); a block that declares `direct_feedthrough` gets its outputs' dependencies
OUTPUT_UNKNOWN = re.compile(rb'(<Unknown index="(\d+)")\s*/>')
FEEDTHROUGH_ATTRIBUTE = "direct_feedthrough"


@dataclass(frozen=True)
class Block:
    """One block script and the files bundled with it into `<name>.fmu`."""

    name: str  # the Fmi2Slave class: modelIdentifier and FMU file name
    script: Path
    bundled: tuple[Path, ...]  # sibling modules it imports, then requirements.txt if present
    # the class's `direct_feedthrough = {output: (inputs it depends on directly), ...}` (unlisted
    # outputs depend on no input); None if not declared: then every output depends on every input
    feedthrough: tuple[tuple[str, tuple[str, ...]], ...] | None = None

    @property
    def guid(self) -> str:
        """A hash of everything that decides the FMU's bytes."""
        digest = hashlib.sha256(f"{RECIPE}\0{pythonfmu.__version__}\0{' '.join(BUILD_OPTIONS)}\0".encode())
        for path in (self.script, *self.bundled):
            digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
        return str(uuid.UUID(bytes=digest.digest()[:16]))


@dataclass(frozen=True)
class BuildOutcome:
    name: str
    path: Path
    built: bool  # False: it was up to date


# ---- finding blocks ---------------------------------------------------------------------------
def _parse(path: Path) -> ast.Module:
    try:
        return ast.parse(path.read_bytes(), filename=str(path))
    except SyntaxError as exc:
        raise BuildError(f"{path}:{exc.lineno}: syntax error: {exc.msg}") from None


def _slave_class(path: Path, tree: ast.Module) -> ast.ClassDef | None:
    """The Fmi2Slave subclass the script declares, None if it declares none."""
    classes = [node for node in tree.body if isinstance(node, ast.ClassDef)
               and any((base.id if isinstance(base, ast.Name) else getattr(base, "attr", None)) == "Fmi2Slave"
                       for base in node.bases)]
    if not classes:
        return None
    if len(classes) > 1:
        raise BuildError(f"{path}: more than one Fmi2Slave class ({', '.join(c.name for c in classes)})")
    declared = SLAVE_DECLARATION.findall(path.read_text())
    if declared != [classes[0].name]:
        raise BuildError(f"{path}:{classes[0].lineno}: declare the block as `class {classes[0].name}(Fmi2Slave):`"
                         " (pythonfmu finds the class by that pattern)")
    return classes[0]


def _declared_feedthrough(path: Path, cls: ast.ClassDef):
    """The class's direct_feedthrough literal as sorted tuples; None if the class has none."""
    for node in cls.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == FEEDTHROUGH_ATTRIBUTE for t in node.targets):
            try:
                value = ast.literal_eval(node.value)
                return tuple(sorted((str(out), tuple(map(str, ins))) for out, ins in value.items()))
            except (ValueError, TypeError, AttributeError):
                raise BuildError(f"{path}:{node.lineno}: {FEEDTHROUGH_ATTRIBUTE} must be a literal"
                                 " {output: (input, ...)}") from None
    return None


def _sibling_imports(path: Path, tree: ast.Module) -> list[Path]:
    """Modules of path's folder that path imports (absolute imports: inside an FMU they are top level)."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            raise BuildError(f"{path}:{node.lineno}: relative import; inside an FMU the bundled modules are"
                             f" top level, write `from {node.module or '...'} import ...`")
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
            [node.module] if isinstance(node, ast.ImportFrom) else []
        for name in names:
            candidate = path.parent / f"{name.split('.')[0]}.py"
            if candidate.is_file() and candidate != path:
                found.append(candidate)
    return found


@functools.cache
def _installed_module_names() -> frozenset[str]:
    """Top-level modules of the standard library and the installed distributions (not sys.path,
    which FMUs loaded into this process extend with their own resources/)."""
    return frozenset(sys.stdlib_module_names) | frozenset(sys.builtin_module_names) | \
        frozenset(importlib.metadata.packages_distributions())


def _bundle(script: Path, tree: ast.Module) -> tuple[Path, ...]:
    helpers: dict[Path, None] = {}
    pending = _sibling_imports(script, tree)
    while pending:
        module = pending.pop()
        if module not in helpers:
            helpers[module] = None
            pending.extend(_sibling_imports(module, _parse(module)))
    taken = _installed_module_names()
    for module in (script, *helpers):
        # all pythonfmu FMUs of a process share one module cache: a bundled name must not shadow another
        if module.stem in taken:
            raise BuildError(f"{module}: module name {module.stem!r} is taken by an installed module; rename it")
    requirements = script.parent / REQUIREMENTS
    return tuple(sorted(helpers)) + ((requirements,) if requirements.is_file() else ())


def find_blocks(blocks_dir: Path) -> list[Block]:
    """Every block script of blocks_dir, sorted by name."""
    blocks_dir = Path(blocks_dir)
    if not blocks_dir.is_dir():
        raise UserError(f"{blocks_dir}: no such blocks folder")
    blocks = []
    for script in sorted(blocks_dir.glob("*.py")):
        tree = _parse(script)
        cls = _slave_class(script, tree)
        if cls is not None:
            blocks.append(Block(cls.name, script, _bundle(script, tree), _declared_feedthrough(script, cls)))
    if not blocks:
        raise BuildError(f"{blocks_dir}: no block (a script declaring `class Name(Fmi2Slave):`)")
    return blocks


# ---- building one FMU -------------------------------------------------------------------------
def fmu_guid(fmu: Path) -> str | None:
    """The GUID in an FMU's modelDescription.xml; None if the file is missing or not an FMU."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            match = GUID_ATTRIBUTE.search(archive.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile):
        return None
    return match.group()[6:-1].decode() if match else None


def _run_pythonfmu(block: Block, dest: Path) -> Path:
    command = [sys.executable, "-m", "pythonfmu", "build", "-f", str(block.script), "-d", str(dest),
               *BUILD_OPTIONS, *map(str, block.bundled)]
    # a fresh interpreter: the build imports the script, which must not land in this process's module cache
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    done = subprocess.run(command, cwd=dest, env=env, capture_output=True, text=True)
    raw = dest / f"{block.name}.fmu"
    if done.returncode != 0 or not raw.is_file():
        lines = (done.stderr or done.stdout).strip().splitlines() or [f"exit code {done.returncode}, no FMU"]
        raise BuildError(f"{block.script}: pythonfmu build failed: {lines[-1]}")
    return raw


def _declare_dependencies(xml: bytes, block: Block) -> bytes:
    """Give every output's <Unknown> the `dependencies` the block declares."""
    variables = list(ElementTree.fromstring(xml).iter("ScalarVariable"))
    index = {v.get("name"): i for i, v in enumerate(variables, start=1)}
    causality = {v.get("name"): v.get("causality") for v in variables}
    declared = dict(block.feedthrough)
    for output, inputs in declared.items():
        wrong = [n for n in inputs if causality.get(n) != "input"]
        if causality.get(output) != "output" or wrong:
            what = f"{output!r} is not an output" if causality.get(output) != "output" else f"{wrong} not inputs"
            raise BuildError(f"{block.script}: {FEEDTHROUGH_ATTRIBUTE}: {what}")

    def dependencies(match: re.Match) -> bytes:
        output = variables[int(match.group(2)) - 1].get("name")
        indices = " ".join(str(index[name]) for name in declared.get(output, ()))
        return match.group(1) + f' dependencies="{indices}"/>'.encode()

    return OUTPUT_UNKNOWN.sub(dependencies, xml)


# a Real variable whose description ends in "[unit]" (optionally followed by a remark in
# parentheses) gets that unit; "[1]" means dimensionless and gets none
REAL_WITH_DESCRIPTION = re.compile(
    rb'(<ScalarVariable [^>]*description="[^"]*\[([^\]"]+)\][^"]*"[^>]*>\s*<Real)(?![^>]*unit=)')
# SI symbols as exponents of FMI 2.0 base units (kg, m, s, A, K, mol, cd, rad)
SI_SYMBOLS = {"kg": {"kg": 1}, "g": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "A": {"A": 1}, "K": {"K": 1},
              "mol": {"mol": 1}, "cd": {"cd": 1}, "rad": {"rad": 1}, "Hz": {"s": -1},
              "N": {"kg": 1, "m": 1, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3}}
SI_FACTORS = {"g": 1e-3}
FACTOR = re.compile(r"([A-Za-z]+)(-?\d*)")
COSIMULATION_ELEMENT = re.compile(rb"(\n(\s*)<CoSimulation [^>]*/>)")


def _declare_units(xml: bytes) -> bytes:
    """FMI units from the descriptions (pythonfmu's Real has no unit attribute), with the
    <UnitDefinitions> that FMI 2.0 requires for every unit used."""
    units: list[bytes] = []

    def with_unit(match: re.Match) -> bytes:
        unit = match.group(2).strip()
        if unit == b"1":
            return match.group(0)
        if unit not in units:
            units.append(unit)
        return match.group(1) + b' unit="' + unit + b'"'

    xml = REAL_WITH_DESCRIPTION.sub(with_unit, xml)
    if not units:
        return xml

    def definitions(match: re.Match) -> bytes:
        indent = match.group(2)
        inner = b"".join(b"\n" + indent + b"\t" + _unit_element(u.decode()).encode() for u in sorted(units))
        return match.group(1) + b"\n" + indent + b"<UnitDefinitions>" + inner + b"\n" + indent + b"</UnitDefinitions>"

    return COSIMULATION_ELEMENT.sub(definitions, xml, count=1)


def _unit_element(unit: str) -> str:
    """<Unit> with its <BaseUnit> exponents when every factor of "a.b/(c.d)" is a known symbol."""
    exponents: dict[str, int] = {}
    factor = 1.0
    numerator, _, denominator = unit.partition("/")
    for part, sign in ((numerator, 1), (denominator.strip("()"), -1)):
        for token in filter(None, part.split(".")):
            match = FACTOR.fullmatch(token)
            if token == "1":
                continue
            if not match or match.group(1) not in SI_SYMBOLS:
                return f'<Unit name="{unit}"/>'
            power = sign * int(match.group(2) or 1)
            factor *= SI_FACTORS.get(match.group(1), 1.0) ** power
            for base, exponent in SI_SYMBOLS[match.group(1)].items():
                exponents[base] = exponents.get(base, 0) + exponent * power
    attributes = "".join(f' {base}="{e}"' for base, e in exponents.items() if e)
    if factor != 1.0:
        attributes += f' factor="{factor:g}"'
    return f'<Unit name="{unit}"><BaseUnit{attributes}/></Unit>'


def _normalise(raw: Path, target: Path, block: Block) -> None:
    """Rewrite pythonfmu's archive: our GUID, no timestamp, declared dependencies, sorted entries,
    fixed dates and modes, units from the descriptions."""
    with zipfile.ZipFile(raw) as source, zipfile.ZipFile(target, "w") as out:
        for name in sorted(source.namelist()):
            data = source.read(name)
            if name == "modelDescription.xml":
                data, found = GUID_ATTRIBUTE.subn(f'guid="{block.guid}"'.encode(), data, count=1)
                data = DATE_ATTRIBUTE.sub(b"", data, count=1)
                if block.feedthrough is not None:
                    data = _declare_dependencies(data, block)
                data = _declare_units(data)
                if not found:
                    raise BuildError(f"{raw.name}: modelDescription.xml has no guid attribute")
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.create_system, info.external_attr = 3, 0o644 << 16  # unix, rw-r--r--
            out.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)


def build_block(block: Block, out_dir: Path, force: bool = False) -> BuildOutcome:
    """Build block into out_dir/<name>.fmu unless an up-to-date one is there (or force)."""
    out_dir = Path(out_dir)
    target = out_dir / f"{block.name}.fmu"
    guid = block.guid
    if not force and fmu_guid(target) == guid:
        return BuildOutcome(block.name, target, built=False)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=".build-", dir=out_dir))
    except OSError as exc:
        raise UserError(f"{out_dir}: cannot create the output folder: {exc.strerror or exc}") from None
    try:
        raw_dir, staged = work / "pythonfmu", work / target.name
        raw_dir.mkdir()
        try:
            _normalise(_run_pythonfmu(block, raw_dir), staged, block)
        except (OSError, zipfile.BadZipFile) as exc:
            raise BuildError(f"{block.script}: cannot write {target.name}: {exc}") from None
        os.replace(staged, target)  # atomic: a concurrent reader sees the old or the new FMU
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return BuildOutcome(block.name, target, built=True)


def build_blocks(blocks_dir: Path | None = None, out_dir: Path | None = None,
                 force: bool = False) -> list[BuildOutcome]:
    """Build every block of blocks_dir (default: the project's) into out_dir (default: its fmus/)."""
    blocks_dir = Path(blocks_dir) if blocks_dir else PROJECT_ROOT / "blocks"
    out_dir = Path(out_dir) if out_dir else PROJECT_ROOT / "fmus"
    return [build_block(block, out_dir, force) for block in find_blocks(blocks_dir)]


def ensure_fresh(fmu_paths) -> list[Path]:
    """Rebuild those of fmu_paths that are the build output (fmus/<Name>.fmu) of a block in the
    blocks/ folder beside fmus/ and are missing or stale; leave every other FMU alone.
    Returns the FMUs rebuilt."""
    wanted: dict[Path, set[str]] = {}
    for fmu in map(Path, fmu_paths):
        fmu = fmu.resolve()
        blocks_dir = fmu.parent.parent / "blocks"
        if fmu.parent.name == "fmus" and fmu.suffix == ".fmu" and blocks_dir.is_dir():
            wanted.setdefault(blocks_dir, set()).add(fmu.stem)
    rebuilt = []
    for blocks_dir, names in wanted.items():
        for block in find_blocks(blocks_dir):
            if block.name in names:
                outcome = build_block(block, blocks_dir.parent / "fmus")
                if outcome.built:
                    rebuilt.append(outcome.path)
    return rebuilt


# ---- command line -----------------------------------------------------------------------------
def add_build_arguments(parser) -> None:
    parser.add_argument("--blocks", type=Path, default=PROJECT_ROOT / "blocks",
                        help="folder of block scripts (default: the project's blocks/)")
    parser.add_argument("--out", type=Path, default=PROJECT_ROOT / "fmus",
                        help="where the FMUs go (default: the project's fmus/)")
    parser.add_argument("--force", action="store_true", help="rebuild even the FMUs that are up to date")


def build_main(args) -> int:
    for outcome in build_blocks(args.blocks, args.out, args.force):
        print(f"{'built' if outcome.built else 'up to date':<10}  {_shown(outcome.path)}")
    return 0


def _shown(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)
