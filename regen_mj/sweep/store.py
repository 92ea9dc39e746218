"""The sweep's output folder: the manifest and lock (`Folder`), one Parquet part per finished task,
the parts read back for a resume and combined.
"""

from __future__ import annotations

import fcntl
import hashlib
import io
import json
from pathlib import Path
from typing import Any

from ..errors import OutputError
from .spec import Plan, Spec


MANIFEST = "sweep.json"
PARTS = "parts"
RESULTS = "results.parquet"
SUMMARY_CSV = "summary.csv"
SUMMARY_JSON = "summary.json"
LOCK = ".sweep.lock"
TABLE_COLUMNS = ("row", "key", "engine", "error")


class Folder:
    """DIR of one sweep: the manifest binds it to one spec and one regen-mj; a lock keeps a second
    sweep out; ``parts/`` holds one Parquet file per finished task.

    `Folder.check` looks without writing (the command checks everything, the Dask connection
    included, before it creates anything); the constructor creates, locks and writes the manifest.
    """

    @staticmethod
    def manifest_of(spec: Spec) -> dict[str, Any]:
        from ..distributed import identity

        version, source = identity()
        return {"command": "regen-mj sweep", "spec": spec.document,
                "spec_sha256": hashlib.sha256(json.dumps(spec.document, sort_keys=True).encode()).hexdigest(),
                "regen_mj": version, "source": source, "runs": len(spec.rows)}

    @classmethod
    def check(cls, out: Path, spec: Spec, *, force: bool) -> tuple[bool, bool]:
        """(the folder exists, it holds this sweep: its parts count) without writing anything;
        OutputError for a folder that cannot be this sweep's (files of another command, a sweep of
        another spec or regen-mj without ``force``, a file in its place)."""
        from ..files import check_output_dir

        # the lock marks a sweep's folder too: a sweep killed before its manifest was written
        check_output_dir(out, "--out", command="regen-mj sweep", marker=(MANIFEST, LOCK), force=True)
        return out.exists(), cls._same_sweep(out, spec, force=force)

    @classmethod
    def _same_sweep(cls, out: Path, spec: Spec, *, force: bool) -> bool:
        """Whether ``out``'s manifest is this sweep's; OutputError for another one without ``force``."""
        path = out / MANIFEST
        if not path.exists():
            return False
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError):
            old = {}
        manifest = cls.manifest_of(spec)
        same = isinstance(old, dict) and all(old.get(k) == manifest[k] for k in ("spec_sha256", "regen_mj", "source"))
        if not same and not force:
            old = old if isinstance(old, dict) else {}
            what = ("another spec" if old.get("spec_sha256") != manifest["spec_sha256"] else
                    f"regen-mj {old.get('regen_mj')} (source {old.get('source')}), not this "
                    f"{manifest['regen_mj']} (source {manifest['source']})")
            raise OutputError(f"--out {str(out)!r} holds a sweep of {what}; name a new folder, or pass "
                              "--force to discard its results and start again")
        return same

    def __init__(self, out: Path, spec: Spec, *, force: bool):
        _, same = self.check(out, spec, force=force)
        self.out, self.parts = out, out / PARTS
        self.parts.mkdir(parents=True, exist_ok=True)
        self._lock = open(out / LOCK, "a")  # noqa: SIM115 - held for the life of the sweep
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise OutputError(f"--out {str(out)!r}: another regen-mj sweep is writing this folder") from None
        try:
            same = self._same_sweep(out, spec, force=force)  # again, under the lock
        except BaseException:
            self.close()
            raise
        if not same:
            self.clear()
        from ..files import write_atomic

        write_atomic(out / MANIFEST, (json.dumps(self.manifest_of(spec), indent=1, sort_keys=True) + "\n").encode())
        for stale in self.parts.iterdir():  # temporaries of a killed run (we hold the lock)
            if stale.name.endswith(".partial"):
                stale.unlink(missing_ok=True)

    def discard(self) -> None:
        """Remove what the constructor created in a folder that did not exist (a sweep that failed
        before its first part leaves nothing behind)."""
        self.close()
        for path in (self.out / MANIFEST, self.out / LOCK):
            path.unlink(missing_ok=True)
        for path in (self.parts, self.out):
            try:
                path.rmdir()  # only if empty: never a file that someone else put there
            except OSError:
                pass

    def clear(self) -> None:
        for path in self.parts.glob("*.parquet"):
            path.unlink()
        for name in (RESULTS, SUMMARY_CSV, SUMMARY_JSON):
            (self.out / name).unlink(missing_ok=True)
        for path in self.out.glob("heatmap_*.png"):
            path.unlink()

    def close(self) -> None:
        if not self._lock.closed:
            self._lock.close()  # releases the flock

    def read_parts(self):
        """(tables, metadata of each) of the finished parts."""
        import pyarrow.parquet as pq

        tables, meta = [], []
        for path in sorted(self.parts.glob("*.parquet")):
            try:
                table = pq.read_table(path)
            except Exception as exc:  # a part is only ever published whole: this is damage
                raise OutputError(f"{str(path)!r} cannot be read ({exc}); remove it and run again to "
                                  "recompute its runs") from None
            tables.append(table)
            raw = (table.schema.metadata or {}).get(b"regen_mj_task", b"{}")
            meta.append({"file": path.name, **json.loads(raw)})
        return tables, meta

    def write_part(self, table) -> Path:
        import pyarrow.parquet as pq

        from ..files import write_atomic

        keys = sorted(table.column("key").to_pylist())
        name = hashlib.sha256("\n".join(keys).encode()).hexdigest()[:20] + ".parquet"
        buffer = io.BytesIO()
        pq.write_table(table, buffer)
        return write_atomic(self.parts / name, buffer.getvalue())


def part_table(plan_: Plan, result: dict[str, Any], meta: dict[str, Any]):
    import pyarrow as pa

    records = []
    for row, metrics, error in result["rows"]:
        record: dict[str, Any] = {"row": row, "key": plan_.keys[row]}
        record.update({d: plan_.columns[row].get(d) for d in plan_.option_dests})
        record["engine"] = meta["engines"][row]
        record["error"] = error
        record.update(metrics)
        records.append(record)
    names = list(dict.fromkeys(k for record in records for k in record))  # from_pylist reads row 0's keys only
    table = pa.Table.from_pylist([{k: record.get(k) for k in names} for record in records])
    fields = []
    for f in table.schema:  # metrics as float64 (an int-valued metric or an all-null one alike)
        numeric = f.name not in plan_.option_dests and f.name not in TABLE_COLUMNS
        fields.append(pa.field(f.name, pa.float64()) if numeric else
                      pa.field(f.name, pa.string()) if f.name in ("engine", "error", "key") else f)
    table = table.cast(pa.schema(fields))
    info = {k: v for k, v in meta.items() if k != "engines"}
    return table.replace_schema_metadata({b"regen_mj_task": json.dumps(info).encode()})


def combine(tables):
    import pyarrow as pa

    if not tables:
        return None
    table = pa.concat_tables(tables, promote_options="permissive")
    return table.sort_by("row")


def keys_in_parts(parts: Path, plan_: Plan) -> set[str]:
    """The keys of ``plan_``'s runs that the part files in ``parts`` hold (read-only)."""
    import pyarrow.parquet as pq

    keys: set[str] = set()
    for path in sorted(parts.glob("*.parquet")):
        try:
            keys.update(pq.read_table(path, columns=["key"]).column("key").to_pylist())
        except Exception:  # damage: the locked read (Folder.read_parts) reports it
            continue
    return keys & set(plan_.keys)
