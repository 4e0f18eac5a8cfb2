"""Building the FMUs: one pythonfmu FMU per model of ``components.catalog``.

Each FMU bundles, in its ``resources/``, the ``components`` package, the shared wrapper
``biplane_fmu_support`` and ``build_stamp.json`` (components version and source digest, support
digest, script digest, build time), and carries a documentation page generated from its block.
The builder runs in this process (pythonfmu's ``FmuBuilder.build_FMU``): it imports the FMU
script and instantiates the slave once to write the model description.

FMI 3.0 (``fmi=3``): the same FMU, then rewritten by :func:`_to_fmi3`: the FMI 3.0 model
description written from the FMI 2.0 one (:func:`biplane_fmu_support.fmi3.model_description`),
the binary's FMI 3.0 front end in ``binaries/x86_64-linux/``, the documentation naming FMI 3.0
functions; the stamp says ``"fmi_version": "3.0"``. The file is ``<Model>_fmi3.fmu``
(:func:`fmu_path`), so both versions can share one folder.

Model Exchange (``model_exchange=True``; the command ``build --fmi 3`` asks for it): the models
of :data:`MODEL_EXCHANGE` (the plant) also as an FMI 3.0 Model Exchange FMU,
``<Model>_me.fmu``: the FMI 3.0 FMU with the model description of
:func:`biplane_fmu_support.model_exchange.model_description` and a stamp that says
``"interface": "ModelExchange"`` (so its ``instantiationToken`` is its own). The co-simulation
FMUs are not touched by it.

Public API: :func:`build_fmus`, :func:`ensure_built`, :func:`stale_or_missing`, :func:`fmu_path`,
:func:`read_stamp`, :func:`current_stamp`, :func:`check_same_build`, :func:`parse_fmi_versions`;
``main_build(args)`` for the ``biplane-cosim build [--out DIR] [--fmi 2|3|2,3]`` command.
"""
from __future__ import annotations

import contextlib
import datetime
import functools
import hashlib
import importlib.util
import itertools
import json
import os
import shutil
import sys
import zipfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from components.catalog import MODELS, block_class, check, model

from . import native_loader
from .cosim import interruption

#: The ``fmus`` package folder (FMU scripts and ``biplane_fmu_support``).
FMUS_DIR = Path(__file__).resolve().parent.parent / "fmus"
#: The ``components`` package folder bundled by default.
COMPONENTS_DIR = FMUS_DIR.parent / "components"
SUPPORT_DIR = FMUS_DIR / "biplane_fmu_support"
#: Default output folder (ignored by git).
DEFAULT_OUT = FMUS_DIR / "build"
STAMP_ARCNAME = "resources/build_stamp.json"
#: The digest of every member of a built FMU, written last by the build.
CONTENTS_ARCNAME = "resources/build_contents.json"
#: Stamp keys that decide whether an FMU is up to date.
_IDENTITY_KEYS = ("components_version", "components_digest", "support_digest", "script_digest",
                  "pythonfmu_version", "loader_digest", "fmi_version")
#: The FMI versions the build makes.
FMI_VERSIONS = (2, 3)
#: What an FMI 3.0 FMU's file name adds to the model name.
FMI3_SUFFIX = "_fmi3"
#: ... and an FMI 3.0 Model Exchange FMU's.
ME_SUFFIX = "_me"
#: The models built as Model Exchange FMUs too (``model_exchange=True``), with the output
#: signal holding their continuous states (``biplane_fmu_support.model_exchange.STATE_SIGNAL``).
MODEL_EXCHANGE = {"BiplanePlant": "state"}


class BuildError(RuntimeError):
    """An FMU could not be built, or FMUs of one run come from different builds."""


def model_names() -> list[str]:
    """All model names of the catalog, in catalog order."""
    return list(MODELS)


def script(model_name: str) -> tuple[str, str]:
    """The FMU script of ``model_name``: its file name and its source.

    Generated from the model registry (``BiplanePlant`` -> ``biplane_plant.py``;
    :meth:`components.catalog.Model.script_source`).
    """
    try:
        entry = model(model_name)
    except KeyError as e:
        raise BuildError(str(e.args[0])) from None
    return f"{entry.script_name}.py", entry.script_source()


def fmu_path(model_name: str, out_dir: Path | str | None = None, fmi: int = 2,
             model_exchange: bool = False) -> Path:
    """Where the FMU of ``model_name`` for FMI version ``fmi`` is (or will be) built.

    ``<Model>.fmu`` for FMI 2.0, ``<Model>_fmi3.fmu`` for FMI 3.0, ``<Model>_me.fmu`` for FMI 3.0
    Model Exchange (``model_exchange``).
    """
    suffix = FMI3_SUFFIX if _check_fmi(fmi) == 3 else ""
    if model_exchange:
        if fmi != 3:
            raise BuildError("Model Exchange FMUs are built for FMI 3.0 only")
        suffix = ME_SUFFIX
    return Path(out_dir if out_dir is not None else DEFAULT_OUT) / f"{model_name}{suffix}.fmu"


def _check_fmi(fmi: int) -> int:
    if fmi not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi!r} is not built; the versions are "
                         f"{', '.join(map(str, FMI_VERSIONS))}")
    return fmi


def parse_fmi_versions(text: str) -> list[int]:
    """The FMI versions of ``--fmi`` (``"2"``, ``"3"``, ``"2,3"``), in order, once each.

    Raises BuildError naming the versions known.
    """
    versions: list[int] = []
    for part in text.split(","):
        try:
            version = int(float(part.strip()))
        except ValueError:
            raise BuildError(f"--fmi {text!r}: {part.strip()!r} is not an FMI version; give "
                             f"2, 3 or 2,3") from None
        if version not in versions:
            versions.append(_check_fmi(version))
    return versions


def _check_models(models: Iterable[str] | None) -> list[str]:
    known = model_names()
    names = known if models is None else list(models)
    unknown = [m for m in names if m not in known]
    if unknown:
        raise BuildError(f"unknown model(s) {', '.join(unknown)}; known models: {', '.join(known)}")
    return names


# -- stamps ---------------------------------------------------------------------------------------
_probe_counter = itertools.count()


def components_identity(components_dir: Path | str | None = None) -> tuple[str, str]:
    """``(__version__, source_digest())`` of the ``components`` package in ``components_dir``.

    Computed by that package's own code (loaded under a private name, then discarded).
    """
    root = Path(components_dir or COMPONENTS_DIR).resolve()
    name = f"_biplane_components_probe_{next(_probe_counter)}"
    spec = importlib.util.spec_from_file_location(name, root / "__init__.py",
                                                  submodule_search_locations=[str(root)])
    if spec is None or spec.loader is None:
        raise BuildError(f"{root} is not a components package (no __init__.py)")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
        return str(module.__version__), str(module.source_digest())
    finally:
        for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
            del sys.modules[key]


def current_stamp(model_name: str, components_dir: Path | str | None = None,
                  fmi: int = 2) -> dict[str, Any]:
    """The stamp an FMU of ``model_name`` built now would carry (without ``build_time``).

    An FMI 3.0 FMU's also says ``"fmi_version": "3.0"`` (an FMI 2.0 one has no such key).
    """
    import pythonfmu  # deferred: pythonfmu (11 ms); only a build needs it, --help loads this module
    tree_digest = _support_module().tree_digest
    version, digest = components_identity(components_dir)
    return {"model_name": model_name, "components_version": version,
            "components_digest": digest, "support_digest": tree_digest(SUPPORT_DIR),
            "script": script(model_name)[0],
            "script_digest": hashlib.sha256(script(model_name)[1].encode()).hexdigest()[:16],
            "pythonfmu_version": pythonfmu.__version__,
            "loader_digest": native_loader.source_digest(_check_fmi(fmi)),
            **({"fmi_version": "3.0"} if fmi == 3 else {})}


def read_stamp(path: Path | str) -> dict[str, Any]:
    """The build stamp inside the FMU file ``path``; raises BuildError if it has none."""
    try:
        with zipfile.ZipFile(path) as zf:
            return json.loads(zf.read(STAMP_ARCNAME).decode("utf-8"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as e:
        raise BuildError(f"{path}: no readable {STAMP_ARCNAME} ({e}); rebuild it with "
                         f"'biplane-cosim build'") from None


def _member_digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _zip_tree_digest(zf: zipfile.ZipFile, prefix: str) -> str:
    """``components.tree_digest`` of the ``*.py`` members under ``prefix`` of an archive."""
    rel = [n[len(prefix):] for n in zf.namelist() if n.startswith(prefix) and n.endswith(".py")
           and "__pycache__" not in n.split("/")]
    h = hashlib.sha256()
    for name in sorted(rel, key=lambda n: tuple(n.split("/"))):     # as Path objects sort
        h.update(name.encode())
        h.update(b"\0")
        h.update(zf.read(prefix + name).replace(b"\r\n", b"\n"))
        h.update(b"\0")
    return h.hexdigest()[:16]


def write_contents(fmu: Path | str) -> None:
    """Add :data:`CONTENTS_ARCNAME` to the built FMU ``fmu``: the digest of every other member."""
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as zf:
        contents = {i.filename: _member_digest(zf.read(i)) for i in zf.infolist()
                    if not i.is_dir()}
        zf.writestr(CONTENTS_ARCNAME, json.dumps(contents, indent=1, sort_keys=True))


def modified_members(path: Path | str) -> list[str]:
    """What in the FMU file ``path`` is not as its build left it, checked against its stamp.

    Read once per file and version of it (path, size, modification time): ``validate``'s
    warning and the master's refusal ask for the same FMUs.

    The ``components`` and support packages against the stamp's ``components_digest`` and
    ``support_digest``, the FMU's script against ``script_digest``, and every member against
    :data:`CONTENTS_ARCNAME` (an FMU built before it was written has none: the three digests
    only). Nothing of the FMU is executed.

    Parameters
    ----------
    path : path
        A built FMU (with a build stamp).

    Returns
    -------
    list of str
        One line per difference (``"resources/biplane_plant.py: changed"``); empty if none.
    """
    st = os.stat(path)
    return list(_modified_members(str(path), st.st_size, st.st_mtime_ns))


@functools.lru_cache(maxsize=64)
def _modified_members(path: str, size: int, mtime_ns: int) -> tuple[str, ...]:
    """:func:`modified_members` of one version of the file (``size`` and ``mtime_ns`` key it)."""
    stamp = read_stamp(path)
    out = []
    with zipfile.ZipFile(path) as zf:
        names = {i.filename for i in zf.infolist() if not i.is_dir()}
        for prefix, key in (("resources/components/", "components_digest"),
                            ("resources/biplane_fmu_support/", "support_digest")):
            digest = _zip_tree_digest(zf, prefix)
            if digest != stamp.get(key):
                out.append(f"{prefix}: digest {digest}, the stamp's {key} {stamp.get(key)}")
        script_member = f"resources/{stamp.get('script')}"
        if script_member not in names:
            out.append(f"{script_member}: missing")
        elif _member_digest(zf.read(script_member)) != stamp.get("script_digest"):
            out.append(f"{script_member}: digest {_member_digest(zf.read(script_member))}, "
                       f"the stamp's script_digest {stamp.get('script_digest')}")
        if CONTENTS_ARCNAME in names:
            try:
                contents = json.loads(zf.read(CONTENTS_ARCNAME))
            except ValueError:
                return (*out, f"{CONTENTS_ARCNAME}: not readable")
            for name in sorted(names - {CONTENTS_ARCNAME}):
                if name not in contents:
                    out.append(f"{name}: added")
                elif _member_digest(zf.read(name)) != contents[name]:
                    out.append(f"{name}: changed")
            out += [f"{name}: removed" for name in sorted(set(contents) - names)]
    return tuple(dict.fromkeys(out))


def check_same_build(paths: Sequence[Path | str]) -> dict[str, Any]:
    """Check that the FMUs ``paths`` come from one ``components`` and support code.

    All pythonfmu FMUs of a process share one interpreter, so a master calls this before
    instantiating any of them. Returns the common stamp identity; raises BuildError listing the
    FMUs and their versions otherwise.
    """
    keys = ("components_version", "components_digest", "support_digest")
    stamps = {str(p): read_stamp(p) for p in paths}
    identities = {tuple(s.get(k) for k in keys) for s in stamps.values()}
    if len(identities) > 1:
        lines = [f"  {p}: components {s.get('components_version')} digest "
                 f"{s.get('components_digest')}, support {s.get('support_digest')}"
                 for p, s in stamps.items()]
        raise BuildError("the FMUs of this run were built from different code; they cannot run "
                         "in one process (rebuild them with 'biplane-cosim build'):\n"
                         + "\n".join(lines))
    return dict(zip(keys, identities.pop())) if identities else {}


def stale_or_missing(out_dir: Path | str | None = None,
                     models: Iterable[str] | None = None, fmi: int = 2) -> list[str]:
    """Models whose FMU in ``out_dir`` is missing, unreadable or built from other sources.

    Their FMU for FMI version ``fmi``.
    """
    names = _check_models(models)
    stale = []
    for name in names:
        path = fmu_path(name, out_dir, fmi)
        if not path.is_file():
            stale.append(name)
            continue
        try:
            stamp = read_stamp(path)
        except BuildError:
            stale.append(name)
            continue
        now = current_stamp(name, fmi=fmi)
        if any(stamp.get(k) != now.get(k) for k in _IDENTITY_KEYS):
            stale.append(name)
    return stale


# -- building -------------------------------------------------------------------------------------
@contextlib.contextmanager
def _project_on_path() -> Iterator[None]:
    """The repository root and ``fmus/`` on ``sys.path``, restored afterwards.

    The builder imports the FMU script, which imports ``biplane_fmu_support`` and ``components``.
    """
    saved = list(sys.path)
    sys.path[:0] = [p for p in (str(FMUS_DIR), str(FMUS_DIR.parent)) if p not in sys.path]
    try:
        yield
    finally:
        sys.path[:] = saved


def _support_module() -> Any:
    """The support package under the top-level name the FMU scripts import it by."""
    with _project_on_path():
        # importable only once _project_on_path() has put fmus/ on sys.path
        import biplane_fmu_support
    return biplane_fmu_support


@contextlib.contextmanager
def _build_context() -> Iterator[Any]:
    """``sys.path`` for the builder and the support package's build mode."""
    with _project_on_path():
        support = _support_module()
        with support.building():
            yield support


def _copy_package(src: Path, dest: Path) -> Path:
    shutil.copytree(src, dest, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo"))
    return dest


def _build_one(name: str, out_dir: Path, components_dir: Path, binary: Path,
               fmi: int = 2, model_exchange: bool = False) -> Path:
    # deferred: pythonfmu (11 ms); only a build needs it, --help loads this module
    from pythonfmu.builder import FmuBuilder

    # importable only once _project_on_path() has put fmus/ on sys.path
    from biplane_fmu_support.documentation import write_documentation

    script_name, source = script(name)
    try:
        cls = block_class(name)
    except (ImportError, AttributeError) as e:
        raise BuildError(f"{name}: cannot import its component ({e})") from e
    stamp = current_stamp(name, components_dir, fmi)
    if model_exchange:
        stamp["interface"] = "ModelExchange"
    stamp["build_time"] = datetime.datetime.now(datetime.timezone.utc).isoformat(
        timespec="seconds")
    with interruption.temporary_directory(prefix=f"biplane_build_{name}_") as tmp:
        stage = Path(tmp)
        project = [_copy_package(components_dir, stage / "project" / "components"),
                   _copy_package(SUPPORT_DIR, stage / "project" / "biplane_fmu_support")]
        stamp_file = stage / "project" / "build_stamp.json"
        stamp_file.write_text(json.dumps(stamp, indent=2), encoding="utf-8")
        project.append(stamp_file)
        doc = write_documentation(cls, stamp, stage / "documentation")
        script_file = stage / "script" / script_name
        script_file.parent.mkdir()
        script_file.write_text(source, encoding="utf-8")
        built = FmuBuilder.build_FMU(script_file, dest=stage / "out", project_files=project,
                                     documentation_folder=doc, needsExecutionTool=False,
                                     canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        built = Path(built)
        if built.name != f"{name}.fmu":
            raise BuildError(f"{script_name}: the builder named the FMU {built.name}; the slave "
                             f"class must be named {name}")
        replace = _to_fmi3(built) if fmi == 3 else None
        if replace is not None and model_exchange:
            # deferred: importable once _project_on_path() has put fmus/ on sys.path
            from biplane_fmu_support import model_exchange as me
            replace["modelDescription.xml"] = me.model_description(
                replace["modelDescription.xml"], MODEL_EXCHANGE[name])
        native_loader.install(built, binary, fmi, replace)
        write_contents(built)
        target = fmu_path(name, out_dir, fmi, model_exchange)
        # one temporary name per process: two builds of the same folder at once (two test
        # workers, two shells) must not write into each other's file
        tmp_target = target.with_name(f"{target.name}.{os.getpid()}.tmp")
        shutil.copy2(built, tmp_target)
        os.replace(tmp_target, target)        # never leave a half-written FMU behind
    return target


def _to_fmi3(fmu: Path) -> dict[str, bytes]:
    """What the FMI 3.0 FMU replaces in the FMI 2.0 one pythonfmu built at ``fmu``.

    Its model description, and the documentation naming FMI 3.0 functions.
    """
    # importable only once _project_on_path() has put fmus/ on sys.path
    from biplane_fmu_support import fmi3
    with zipfile.ZipFile(fmu) as zf:
        replace = {"modelDescription.xml": fmi3.model_description(zf.read("modelDescription.xml"))}
        for item in zf.namelist():
            if item.startswith("documentation/") and item.endswith((".html", ".md")):
                text = zf.read(item).decode("utf-8").replace("FMI 2.0", "FMI 3.0")
                replace[item] = fmi3.rename(text).encode("utf-8")
    return replace


def build_fmus(out_dir: Path | str | None = None, models: Iterable[str] | None = None,
               components_dir: Path | str | None = None,
               fmi: int | Iterable[int] = 2, model_exchange: bool = False) -> list[Path]:
    """Build the FMUs of ``models`` (default: all of the catalog) into ``out_dir``.

    Parameters
    ----------
    out_dir : path, optional
        Output folder (default ``fmus/build/``), created if needed.
    models : iterable of str, optional
        Model names (``"BiplanePlant"``, ...).
    components_dir : path, optional
        The ``components`` folder to bundle and stamp (default: the project's). The model
        description always comes from the ``components`` imported in this process, so another
        folder is only meant for a copy with the same interface (e.g. to test the version check).
    fmi : int or iterable of int
        The FMI version (2 or 3), or several (``(2, 3)``): each model is built for each.
    model_exchange : bool
        With FMI 3.0 among the versions: the models of ``models`` that are in
        :data:`MODEL_EXCHANGE` also as FMI 3.0 Model Exchange FMUs (``<Model>_me.fmu``).

    Returns
    -------
    list of Path
        The FMU files, in the order of ``models``, for each version in the order given; the
        Model Exchange FMUs after the FMI 3.0 ones.
    """
    versions = [_check_fmi(v) for v in ([fmi] if isinstance(fmi, int) else fmi)]
    names = _check_models(models)
    problems = check()
    if problems:
        raise BuildError("the model registry (components/catalog.py) is inconsistent: "
                         + "; ".join(problems))
    out = Path(out_dir if out_dir is not None else DEFAULT_OUT)
    out.mkdir(parents=True, exist_ok=True)
    cdir = Path(components_dir or COMPONENTS_DIR).resolve()
    paths = []
    with interruption.temporary_directory(prefix="biplane_loader_") as tmp, _build_context():
        for version in versions:
            try:
                binary = native_loader.compile_loader(Path(tmp), version)
            except native_loader.LoaderUnavailable as e:
                raise BuildError(f"cannot build the FMUs' binary "
                                 f"({native_loader.SOURCES[version].relative_to(FMUS_DIR.parent)}"
                                 f"), the one library of every FMU: {e}") from e
            for name in names:
                paths.append(_build_one(name, out, cdir, binary, version))
            if version == 3 and model_exchange:
                for name in (n for n in names if n in MODEL_EXCHANGE):
                    paths.append(_build_one(name, out, cdir, binary, version, True))
    return paths


def ensure_built(out_dir: Path | str | None = None,
                 models: Iterable[str] | None = None, fmi: int = 2) -> list[Path]:
    """Build only the missing or stale FMUs of ``models``; returns all their paths.

    Their FMUs for FMI version ``fmi``.
    """
    names = _check_models(models)
    todo = stale_or_missing(out_dir, names, fmi)
    if todo and fmi == 2:
        build_fmus(out_dir, todo)
    elif todo:
        build_fmus(out_dir, todo, fmi=fmi)
    return [fmu_path(n, out_dir, fmi) for n in names]


def main_build(args: Any) -> int:
    """``biplane-cosim build [--out DIR] [--models ...] [--fmi 2|3|2,3]``: build, list the FMUs.

    With FMI 3.0, the Model Exchange FMUs too (``model_exchange``).
    """
    out = getattr(args, "out", None)
    models = getattr(args, "models", None) or None
    versions = getattr(args, "fmi", None) or [2]
    if isinstance(versions, str):
        versions = parse_fmi_versions(versions)
    paths = build_fmus(out, models, fmi=versions, model_exchange=3 in versions)
    for p in paths:
        print(p)
    return 0
