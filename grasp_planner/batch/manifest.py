"""Batch manifests: the YAML list of jobs of ``plan-grasp batch``, validated by pydantic.

A manifest is a mapping with ``jobs`` (required) and ``defaults`` (optional)::

    defaults:                 # apply to every job unless the job says otherwise
      samples: 500            # disturbance samples per grasp (the object file's otherwise)
    jobs:
      - object: robots/allegro_sphere.yaml     # one object file ...
        model: ellipse
      - id: boxes
        object: grasps/box_*.yaml              # ... or a glob pattern: one grasp per file
        objective: max_margin
      - hand: allegro_right_hand               # a synthesis job: search N candidates
        object: objects/mug.yaml
        search: 50
        seed: 3

Job fields: ``id`` (default ``job<i>``, i the job's index; ids are unique), ``object``
(required: an object file or glob pattern, relative to the manifest's folder), ``hand``
(URDF path or robot name; overrides the object file's ``robot``), ``model``,
``objective``, ``samples`` (disturbance samples; 0 skips the disturbances), ``seed``
(disturbance seed of an object job, search seed of a synthesis job) and ``search`` (the
number of candidates, at most :data:`MAX_SEARCH`, which makes the job a synthesis job).
``defaults`` takes the same fields but ``id``, ``object`` and ``search``.

Unknown keys and bad values are errors of the whole manifest, one line naming the file
and the field (``batch.yaml: jobs[3].model: unknown model 'elipse'; did you mean
'ellipse'?``), found before anything runs. Problems inside the files a job names (a
missing or invalid object file, an unknown robot) are found by the workers and become
failed rows, so one bad job does not stop the batch.

:func:`expand` turns the jobs into *units*, the pieces of work a result row comes from:
one :class:`GraspUnit` per object file (a glob expands here, in sorted order) and one
:class:`SearchUnit` per synthesis job (its rows are the ranked candidates).
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import (
    BeforeValidator,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from grasp_planner.errors import InputError, UnknownNameError, printable, quote
from grasp_planner.io.object_schema import _FieldError, _Strict, one_line
from grasp_planner.search.synthesis import MAX_CANDIDATES

if TYPE_CHECKING:
    from grasp_planner.optimize.options import ForceOptions

#: The largest manifest read [bytes] (globs keep real ones small: a job per line or two).
MAX_MANIFEST = 64 * 2**20
#: The largest ``samples`` and ``seed``: the results' int64 columns hold them.
MAX_INT64 = 2**63 - 1
#: The most candidates a synthesis job may search (``search: N``): the search's own cap.
MAX_SEARCH = MAX_CANDIDATES


def _choice(kind: str, options_of: str):
    def check(value: Any) -> Any:
        from grasp_planner.mechanics.limit_surface import MODELS
        from grasp_planner.optimize import OBJECTIVES

        options = {"MODELS": MODELS, "OBJECTIVES": OBJECTIVES}[options_of]
        if not isinstance(value, str):
            raise ValueError(f"must be one of {', '.join(options)} (got {value!r})")
        if value not in options:
            raise ValueError(str(UnknownNameError(kind, value, options)))
        return value
    return BeforeValidator(check)


Model = Annotated[str, _choice("model", "MODELS")]
Objective = Annotated[str, _choice("objective", "OBJECTIVES")]


class _Options(_Strict):
    hand: str | None = Field(None, description="URDF path or robot name (overrides the file's)")
    model: Model | None = Field(None, description="limit-surface model (default linear)")
    objective: Objective | None = Field(None, description="objective (default min_alpha)")
    samples: int | None = Field(None, ge=0, description="disturbance samples (0: none)")
    seed: int | None = Field(None, ge=0, description="disturbance seed, or search seed")

    @field_validator("samples", "seed")
    @classmethod
    def _int64(cls, value: int | None) -> int | None:
        if value is not None and value > MAX_INT64:  # the results' columns are int64
            raise ValueError(f"must be at most {MAX_INT64} (got {quote(value)})")
        return value


class JobSpec(_Options):
    id: str | None = Field(None, min_length=1, description="job id (default job<i>)")
    object: str = Field(min_length=1, description="object file or glob pattern (required)")
    search: int | None = Field(None, ge=1, description="synthesis: number of candidates")

    @field_validator("search")
    @classmethod
    def _search_bounded(cls, value: int | None) -> int | None:
        if value is not None and value > MAX_SEARCH:
            raise ValueError(f"at most {MAX_SEARCH} candidates (got {value})")
        return value

    @model_validator(mode="after")
    def _id_chars(self) -> JobSpec:
        # ':' and '#' separate the job id from the grasp in grasp ids: they stay unique.
        if self.id is not None and (any(c in self.id for c in "/:#")
                                    or not self.id.isprintable()):
            raise _FieldError("id", "must not contain '/', ':', '#' or control characters "
                                    f"(got {quote(self.id)})")
        return self


def _some_jobs(value: Any) -> Any:
    if isinstance(value, list) and not value:
        raise ValueError("must list at least one job")
    if not isinstance(value, list):
        raise ValueError(f"must be a list of jobs (got {type(value).__name__})")
    return value


class ManifestSpec(_Strict):
    defaults: _Options = Field(default_factory=lambda: _Options.model_validate({}),
                               description="options of every job")
    jobs: Annotated[list[JobSpec], BeforeValidator(_some_jobs)] = Field(
        description="at least one (required)")

    @model_validator(mode="before")
    @classmethod
    def _jobs_are_mappings(cls, data: Any) -> Any:
        if isinstance(data, Mapping) and "defaults" in data \
                and not isinstance(data["defaults"], Mapping):
            raise _FieldError("defaults", "must be a mapping of job options, e.g. "
                                          f"{{samples: 500}} (got {quote(data['defaults'])})")
        jobs = data.get("jobs") if isinstance(data, Mapping) else None
        for i, job in enumerate(jobs if isinstance(jobs, list) else []):
            if not isinstance(job, Mapping):
                raise _FieldError(f"jobs[{i}]", f"must be a mapping of job fields, e.g. "
                                                f"{{object: file.yaml}} (got {quote(job)})")
        return data


@dataclass(frozen=True)
class Job:
    """One job with its defaults applied; ``digest`` fingerprints the settings for resuming."""

    id: str
    kind: str  # "object" or "synthesis"
    object: str  # as written in the manifest
    hand: str | None
    model: str
    objective: str
    samples: int | None
    seed: int | None
    search: int | None
    base_dir: str  # the manifest's folder: relative paths start here
    where: str  # "manifest.yaml: jobs[i]", for error messages

    @property
    def force_options(self) -> ForceOptions:
        """The force problem's options of this job's analyses."""
        from grasp_planner.optimize.options import ForceOptions

        return ForceOptions(model=self.model, objective=self.objective)

    @property
    def digest(self) -> str:
        """16 hex digits of SHA-256 over the job's settings (not its id, folder or place)."""
        settings = {k: v for k, v in asdict(self).items()
                    if k not in ("id", "base_dir", "where")}
        text = json.dumps(settings, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Manifest:
    """A validated manifest: its source path and its jobs, in order."""

    source: str
    jobs: tuple[Job, ...]


@dataclass(frozen=True)
class GraspUnit:
    """One object file to plan: its row's ``grasp_id`` is ``job_id:path`` (path as listed)."""

    job: Job
    path: str  # relative to job.base_dir, or absolute; the file may not exist

    @property
    def grasp_id(self) -> str:
        return f"{self.job.id}:{self.path}"


@dataclass(frozen=True)
class SearchUnit:
    """A synthesis job: its rows are ``job_id#i`` for its candidates i = 0, 1, ...

    ``grasp_id`` is that of candidate 0, which is also the id of the job's one row when
    the search itself fails.
    """

    job: Job

    @property
    def grasp_id(self) -> str:
        return f"{self.job.id}#0"


Unit = GraspUnit | SearchUnit


def load_manifest(path: str | os.PathLike) -> Manifest:
    """Read and validate a manifest; :class:`InputError` (one line, file and field) if bad."""
    from grasp_planner.files import read_input

    name = printable(os.fspath(path))
    p = Path(os.fspath(path)).expanduser()
    text = read_input(p, "manifest", MAX_MANIFEST)
    data = _parse(text, name)
    if data is None:
        raise InputError(f"{name}: empty manifest; it needs a list of jobs")
    if not isinstance(data, Mapping):
        raise InputError(f"{name}: expected a mapping with 'jobs' at the top level "
                         f"(got {type(data).__name__})")
    try:
        spec = ManifestSpec.model_validate(data)
    except ValidationError as exc:
        raise one_line(name, exc) from None
    return _build(spec, name, str(p.resolve().parent))


def _parse(text: str, name: str) -> Any:
    """The YAML of a manifest: :func:`~grasp_planner.io.object_file.parse_yaml`, aliases bounded.

    Without aliases a document has fewer nodes than its text has characters; more than
    that (plus a margin) means aliases expanding it, as in a "billion laughs" file.
    """
    from grasp_planner.io.object_file import parse_yaml

    return parse_yaml(text, name, max_nodes=len(text) + 1000,
                      hint="write the jobs out or use defaults")


def _build(spec: ManifestSpec, source: str, base_dir: str) -> Manifest:
    d = spec.defaults
    jobs: list[Job] = []
    seen: dict[str, int] = {}
    for i, j in enumerate(spec.jobs):
        job_id = j.id if j.id is not None else f"job{i}"
        if job_id in seen:
            raise InputError(f"{source}: jobs[{i}].id: {job_id!r} is also the id of "
                             f"jobs[{seen[job_id]}]; ids must be unique")
        seen[job_id] = i
        jobs.append(Job(
            id=job_id, kind="synthesis" if j.search is not None else "object",
            object=j.object, hand=_pick(j.hand, d.hand), model=_pick(j.model, d.model, "linear"),
            objective=_pick(j.objective, d.objective, "min_alpha"),
            samples=_pick(j.samples, d.samples), seed=_pick(j.seed, d.seed), search=j.search,
            base_dir=base_dir, where=f"{source}: jobs[{i}]",
        ))
    return Manifest(source, tuple(jobs))


def _pick(*values):
    return next((v for v in values if v is not None), None)


def expand(manifest: Manifest, exclude: Iterable[str | os.PathLike] = ()) -> list[Unit]:
    """The units of every job, in manifest order; a glob lists its files in sorted order.

    A glob lists files only: not folders, nothing in or under a folder of ``exclude`` or a
    batch results folder (one with a ``.lock`` and ``part-*.parquet`` files, such as the
    run's own ``--out``), and no file of ``exclude`` (the run's other outputs) — so a
    ``**/*`` never plans a run's own results. A pattern that matches no file stays one
    unit (its path the pattern), so the worker reports it as a failed row instead of the
    job vanishing from the results.
    """
    skip = _Outputs(exclude)
    units: list[Unit] = []
    for job in manifest.jobs:
        if job.kind == "synthesis":
            units.append(SearchUnit(job))
            continue
        if glob.has_magic(job.object):
            pattern = os.path.expanduser(job.object)
            try:
                found = glob.glob(pattern, root_dir=job.base_dir, recursive=True)
            except (OSError, ValueError):  # e.g. a NUL byte: the worker says what is wrong
                found = []
            matches = sorted(m for m in found if not skip(os.path.join(job.base_dir, m)))
            units.extend(GraspUnit(job, m) for m in matches or [job.object])
        else:
            units.append(GraspUnit(job, job.object))
    return units


class _Outputs:
    """``outputs(path)``: whether a glob's match is a folder or an output of a run.

    Folders are resolved once each (a million matches share a few folders).
    """

    def __init__(self, exclude: Iterable[str | os.PathLike]):
        self.paths = {os.path.realpath(os.path.expanduser(os.fspath(p))) for p in exclude}
        self._in_output: dict[str, bool] = {}

    def __call__(self, path: str) -> bool:
        if os.path.isdir(path):
            return True
        folder = os.path.realpath(os.path.dirname(path))
        return (os.path.join(folder, os.path.basename(path)) in self.paths
                or self._under_output(folder))

    def _under_output(self, folder: str) -> bool:
        known = self._in_output.get(folder)
        if known is None:
            parent = os.path.dirname(folder)
            known = (folder in self.paths or _is_results_folder(folder)
                     or (parent != folder and self._under_output(parent)))
            self._in_output[folder] = known
        return known


def _is_results_folder(folder: str) -> bool:
    """A folder that ``plan-grasp batch`` writes: its lock file and a part."""
    return os.path.isfile(os.path.join(folder, ".lock")) \
        and bool(glob.glob("part-*.parquet", root_dir=folder))


__all__ = ["GraspUnit", "Job", "Manifest", "SearchUnit", "Unit", "expand", "load_manifest"]
