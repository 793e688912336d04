"""Cache keys.

An instance's key is the sha256 of its ingredients, as canonical JSON:
- step name and target (session id, fold or "all"), and the explicit step version;
- the step's own resolved parameters only (another step's parameter never enters);
- the content digest of each input: for an upstream step, the digest of that entry's output
  bytes as its manifest records them (early cutoff: an upstream rerun that writes the same bytes
  leaves this key unchanged); for source files, their stat-cached digests;
- schemas.SCHEMA_VERSION;
- the environment salt: atcrf version and major.minor of numpy, pyarrow and ortools.
The ingredients are stored in the manifest, so `status --explain` can name what changed.
"""

from __future__ import annotations

import hashlib
import json
from functools import cache, lru_cache
from typing import Any

from schemas import SCHEMA_VERSION

SALTED_PACKAGES = ("numpy", "pyarrow", "ortools")


@lru_cache(maxsize=1)
def environment_salt() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    from stages.session_mcap import atcrf_version

    salt = {"atcrf": atcrf_version()}
    for name in SALTED_PACKAGES:
        try:
            salt[name] = ".".join(version(name).split(".")[:2])
        except PackageNotFoundError:
            salt[name] = "absent"
    return salt


@cache
def code_digest(modules: tuple[str, ...]) -> str | None:
    """sha256 over the source files of `modules` (a package: every .py file below it).

    Not a key ingredient: the explicit version is. It is recorded in each manifest so that
    `status` can warn when code changed under an unchanged version. None when a module has no
    source file (or none are named)."""
    import importlib.util
    from pathlib import Path

    h = hashlib.sha256()
    for name in modules:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.origin or not spec.origin.endswith(".py"):
            return None
        files = [Path(spec.origin)]
        if spec.submodule_search_locations:
            files = sorted(p for folder in spec.submodule_search_locations for p in Path(folder).rglob("*.py"))
        for path in files:
            h.update(f"{name}:{path.name}".encode() + b"\0" + path.read_bytes())
    return h.hexdigest() if modules else None


def ingredients(step: str, target: str, version: int, params: dict[str, Any], inputs: dict[str, Any]) -> dict[str, Any]:
    return {
        "step": step,
        "target": target,
        "version": version,
        "params": params,
        "inputs": inputs,
        "schema_version": SCHEMA_VERSION,
        "env": environment_salt(),
    }


def canonical_json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False, default=str)


def cache_key(ingr: dict[str, Any]) -> str:
    return hashlib.sha256(canonical_json(ingr).encode()).hexdigest()


def instance_inputs(inst, upstream: dict, digests) -> tuple[dict[str, Any], dict[str, Any]]:
    """(digests for the key, values for the step function) of an instance's inputs.

    `upstream` maps each dependency's InstanceId to its committed store Entry; `digests` is the
    run's DigestCache for source files.
    """
    for_key: dict[str, Any] = {}
    for_step: dict[str, Any] = {}
    for r in inst.inputs:
        name = r.input.name
        if r.files is not None:
            for_key[name] = digests.files(r.files.root, r.files.files)
            for_step[name] = r.files.root
        elif r.many:
            for_key[name] = {iid[1]: upstream[iid].outputs_digest for iid in r.instances}
            for_step[name] = {iid[1]: upstream[iid].path for iid in r.instances}
        else:
            (iid,) = r.instances
            for_key[name] = upstream[iid].outputs_digest
            for_step[name] = upstream[iid].path
    return for_key, for_step


def instance_key(inst, upstream: dict, digests) -> tuple[dict[str, Any], str, dict[str, Any]]:
    """(ingredients, key, step-function inputs) of an instance whose dependencies are committed."""
    for_key, for_step = instance_inputs(inst, upstream, digests)
    ingr = ingredients(inst.step.name, inst.target, inst.step.version, inst.params, for_key)
    return ingr, cache_key(ingr), for_step
