"""`atcrf status --explain`: for each instance, cached or not, and which ingredient changed.

Planning computes the keys a run would compute, without running anything: an instance is
cached when its key has an entry; otherwise its ingredients are compared with those of the most
recent entry for the same step and target, and the differences are named (parameter, input,
version, schema, environment). An instance whose upstream is not cached waits on it: its own
key cannot be known until the upstream has written its bytes (early cutoff may still stop there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pipeline.engine.digests import DigestCache
from pipeline.engine.graph import Graph, InstanceId
from pipeline.engine.keys import code_digest, instance_key
from pipeline.engine.store import Entry, Store

CACHED, STALE, WAITS = "cached", "stale", "waits"


@dataclass
class PlanItem:
    id: InstanceId
    state: str
    key: str | None
    reasons: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {
            "step": self.id[0],
            "target": self.id[1],
            "state": self.state,
            "key": self.key,
            "reasons": list(self.reasons),
        }


def plan(
    graph: Graph,
    store: Store,
    digests: DigestCache,
    explain: bool = True,
    failures: dict[tuple[str, str], dict] | None = None,
) -> tuple[list[PlanItem], dict[InstanceId, Entry]]:
    """Every instance's state, and the committed entries of the cached ones.

    `failures` maps (step, key) to the ledger record of a failed attempt, so that an instance
    whose current key already failed says so (and why) instead of only what changed."""
    entries: dict[InstanceId, Entry] = {}
    previous: dict[str, dict[str, dict]] = {}
    items: list[PlanItem] = []
    for iid, inst in graph.instances.items():
        blocked = [d for d in inst.deps if d not in entries]
        if blocked:
            items.append(PlanItem(iid, WAITS, None, (f"waits on {blocked[0][0]} {blocked[0][1]}",)))
            continue
        try:
            ingr, key, _ = instance_key(inst, entries, digests)
        except OSError as exc:
            items.append(PlanItem(iid, STALE, None, (f"cannot read input: {exc}",)))
            continue
        hit = store.lookup(inst.step.name, key)
        if hit is not None:
            entries[iid] = hit
            items.append(PlanItem(iid, CACHED, key))
            continue
        reasons: tuple[str, ...] = ()
        if explain:
            if inst.step.name not in previous:
                previous[inst.step.name] = latest_by_target(store, inst.step.name)
            before = previous[inst.step.name].get(inst.target)
            reasons = tuple(differences(before, ingr)) if before else ("never run",)
            failure = (failures or {}).get((inst.step.name, key))
            if failure is not None:
                reasons = (f"failed in run {failure['run_id']}: {failure['error']}",)
        items.append(PlanItem(iid, STALE, key, reasons or ("its cache entry was removed",)))
    digests.save()
    return items, entries


def code_warnings(graph: Graph, entries: dict[InstanceId, Entry]) -> list[str]:
    """Steps whose code changed since cached entries were written, without a version bump."""
    warnings = []
    steps = {inst.step.name: inst.step for inst in graph.instances.values()}
    for name, step in steps.items():
        now = code_digest(step.code)
        older = [e for iid, e in entries.items() if iid[0] == name and e.manifest.get("code_digest") not in (None, now)]
        if now is not None and older:
            warnings.append(
                f"{name}: the source of {', '.join(step.code)} changed since {len(older)} cached entr"
                f"{'y was' if len(older) == 1 else 'ies were'} written, but its version is still {step.version}: "
                "bump the version if what the step writes changed"
            )
    return warnings


def latest_by_target(store: Store, step: str) -> dict[str, dict]:
    """The ingredients of the most recently written entry of each target of a step."""
    latest: dict[str, tuple[str, dict]] = {}
    step_dir = store.root / step
    if not step_dir.is_dir():
        return {}
    for path in step_dir.iterdir():
        if path.name.startswith("."):
            continue
        entry = store.lookup(step, path.name)
        if entry is None:
            continue
        ingr = entry.manifest.get("ingredients", {})
        when = entry.manifest.get("started_at", "")
        target = ingr.get("target")
        if target is not None and (target not in latest or when > latest[target][0]):
            latest[target] = (when, ingr)
    return {t: ingr for t, (_, ingr) in latest.items()}


def differences(before: dict, now: dict) -> list[str]:
    out = []
    if before.get("version") != now["version"]:
        out.append(f"version {before.get('version')} -> {now['version']}")
    old_params, new_params = before.get("params", {}), now["params"]
    for name in sorted(set(old_params) | set(new_params)):
        if old_params.get(name, "<unset>") != new_params.get(name, "<unset>"):
            out.append(f"parameter {name}: {old_params.get(name, '<unset>')!r} -> {new_params.get(name, '<unset>')!r}")
    old_inputs, new_inputs = before.get("inputs", {}), now["inputs"]
    for name in sorted(set(old_inputs) | set(new_inputs)):
        old, new = old_inputs.get(name), new_inputs.get(name)
        if old == new:
            continue
        if isinstance(old, dict) and isinstance(new, dict):
            changed = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
            shown = ", ".join(changed[:3]) + (" ..." if len(changed) > 3 else "")
            out.append(f"input {name} changed for {len(changed)} sessions ({shown})")
        else:
            out.append(f"input {name} changed")
    if before.get("schema_version") != now["schema_version"]:
        out.append(f"schema version {before.get('schema_version')} -> {now['schema_version']}")
    old_env, new_env = before.get("env", {}), now["env"]
    for name in sorted(set(old_env) | set(new_env)):
        if old_env.get(name) != new_env.get(name):
            out.append(f"environment {name} {old_env.get(name)} -> {new_env.get(name)}")
    return out
