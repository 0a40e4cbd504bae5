"""Batch conversion speed: the whole shared library (every sequence and glTF sample in
``../shared/data``) serially in this process, through the local process pool, and
through a Dask LocalCluster; then a rerun with nothing changed.

Figures are ratios within one run (the machine may be shared): the pool's speed-up
over the serial run, the LocalCluster's time against the pool's (with and without
starting the cluster), and the rerun's time as a percentage of the pool's first run,
in this process and as a ``meshseq batch`` command (interpreter start included).
Each configuration runs ``--repeat`` times, interleaved, into a fresh output folder;
the best time counts.  Every configuration's outputs are checked to be the same bytes.
Also prints each asset's measured peak memory against the batch's estimate.

    python3 -m bench.batch [--source DIR ...] [--jobs 2] [--dask-local 2] [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from meshseq import batch as mb

PROJECT_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SOURCE = PROJECT_ROOT.parent / "shared" / "data"


def _outputs(outdir: Path) -> dict[str, bytes]:
    return {str(p.relative_to(outdir)): p.read_bytes() for p in sorted(outdir.rglob("*"))
            if p.is_file() and p.name not in (mb.MANIFEST, mb.LOCK)}


def _timed(run) -> tuple[float, list[dict]]:
    start = time.perf_counter()
    records = run()
    return time.perf_counter() - start, records


def _load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", nargs="+", default=[str(DEFAULT_SOURCE)], help="what to convert")
    parser.add_argument("--jobs", type=int, default=mb.usable_cores(), help="local pool size (default: cores)")
    parser.add_argument("--dask-local", type=int, default=2, help="LocalCluster workers (0: skip Dask)")
    parser.add_argument("--repeat", type=int, default=2, help="runs per configuration; the best counts")
    args = parser.parse_args(argv)
    missing = [s for s in args.source if not os.path.exists(s)]
    if missing:
        print(f"bench.batch: {', '.join(missing)} not found", file=sys.stderr)
        return 1 if os.environ.get("CI", "").lower() == "true" else 0

    work = Path(tempfile.mkdtemp(prefix="meshseq-bench-batch-"))
    import meshseq_format as msq
    from meshseq.demo import demo_sequence
    msq.decode(msq.encode(demo_sequence(frames=4, resolution=6)))  # this process's kernels loaded, as a pool's are not
    print(f"load average before: {_load()}  (cores: {mb.usable_cores()})")
    times: dict[str, list[float]] = {"serial": [], "pool": [], "dask batch": [], "dask with start": []}
    outputs: dict[str, dict[str, bytes]] = {}
    records: list[dict] = []
    for r in range(args.repeat):
        seconds, records_serial = _timed(lambda: mb.batch(args.source, work / f"serial{r}", jobs=1))
        times["serial"].append(seconds)
        outputs["serial"] = _outputs(work / f"serial{r}")
        seconds, records = _timed(lambda: mb.batch(args.source, work / f"pool{r}", jobs=args.jobs))
        times["pool"].append(seconds)
        outputs["pool"] = _outputs(work / f"pool{r}")
        if args.dask_local:
            start = time.perf_counter()
            with mb.dask_client(local_workers=args.dask_local) as client:
                seconds, _ = _timed(lambda: mb.batch(args.source, work / f"dask{r}", executor=client))
            times["dask batch"].append(seconds)
            times["dask with start"].append(time.perf_counter() - start)
            outputs["dask"] = _outputs(work / f"dask{r}")
    print(f"load average after:  {_load()}")
    failed = [rec["output"] for rec in records if rec["status"] != "ok"]
    same = all(o == outputs["serial"] for o in outputs.values())
    best = {name: min(values) for name, values in times.items() if values}

    rerun_api, again = _timed(lambda: mb.batch(args.source, work / "pool0", jobs=args.jobs))
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "meshseq", "batch", *args.source, "-o", str(work / "pool0")],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rerun_cli = time.perf_counter() - start
    skipped = sum(1 for rec in again if rec.get("skipped"))

    print(f"\n{len(records)} assets ({len(failed)} failed{': ' + ', '.join(failed) if failed else ''}), "
          f"{sum(rec.get('input_bytes') or 0 for rec in records) / 2**20:.1f} MiB in, "
          f"{sum(rec.get('bytes') or 0 for rec in records) / 2**20:.2f} MiB out; "
          f"outputs identical in every configuration: {same}")
    print(f"\nbest of {args.repeat} (all times in s; runs interleaved):")
    for name, values in times.items():
        if values:
            print(f"  {name:<16} {best[name]:7.2f}   ({', '.join(f'{v:.2f}' for v in values)})")
    print(f"\nlocal pool of {args.jobs} over serial: {best['serial'] / best['pool']:.2f}x faster")
    if args.dask_local:
        print(f"Dask LocalCluster({args.dask_local}) against the local pool: {best['dask batch'] / best['pool']:.2f}x "
              f"the time ({best['dask with start'] / best['pool']:.2f}x with starting the cluster)")
    print(f"rerun, nothing changed ({skipped} of {len(again)} skipped): {rerun_api:.3f} s in this process = "
          f"{100 * rerun_api / best['pool']:.2f} % of the pool's first run; as 'meshseq batch' {rerun_cli:.2f} s = "
          f"{100 * rerun_cli / best['pool']:.1f} %")
    print("\npeak resident memory against the estimate (MiB), pool run:")
    for rec in sorted(records, key=lambda x: -(x.get("memory_estimate") or 0)):
        print(f"  {rec['output']:<52} {rec['frames']:>5} x {rec['vertices']:>6,}  "
              f"peak {(rec['peak_rss_bytes'] or 0) / 2**20:7.1f}  estimate {rec['memory_estimate'] / 2**20:7.1f}")
    return 0 if same and not failed else 1


if __name__ == "__main__":
    sys.exit(main())
